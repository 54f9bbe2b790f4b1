"""Deprecated alias of mipcli.pipeline.score (moved in issue 17; removed in the next release): the
episode codec is now mipcli.log.codecs.episode, score tables mipcli.metrics.table, report loading
mipcli.pipeline.report, the raw-CDR readers mipcli.log.codecs.fast."""

from mipcli._moved import moved

__getattr__, __dir__ = moved("mipcli.log.pipeline.score", "mipcli.log.codecs.episode", "mipcli.metrics.table", "mipcli.pipeline.score",
                             "mipcli.pipeline.report", "mipcli.log.codecs.fast")
