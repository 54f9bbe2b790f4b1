"""Log-level drivers of the stages: read a log, call the library on in-memory data, write topics.

One module per stage (``pipeline/<stage>.py``); commands stay thin by calling these.
"""
