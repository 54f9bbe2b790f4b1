"""Deprecated alias of mipcli.pipeline.detect (moved in issue 17; removed in the next release)."""

from mipcli._moved import moved

__getattr__, __dir__ = moved("mipcli.log.pipeline.detect", "mipcli.pipeline.detect")
