"""Deprecated alias of mipcli.pipeline.sensor_topics (moved in issue 17; removed in the next release)."""

from mipcli._moved import moved

__getattr__, __dir__ = moved("mipcli.log.pipeline.sensor_topics", "mipcli.pipeline.sensor_topics")
