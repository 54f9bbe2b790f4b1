"""The stage runners: one module per subcommand that runs a stage over a log (detect, track, gaze,
flowmap, plan, simulate, score, report).

Each reads its inputs through :mod:`mipcli.log` (messages decoded by :mod:`mipcli.log.codecs`),
calls its stage on in-memory data, and writes through :mod:`mipcli.log`; what it computes
beyond moving data lives in the stage's package. Commands stay thin by calling these; the flow
is one way, ``commands -> pipeline -> stage`` and ``pipeline -> log`` (docs/architecture.md,
"Layers"; tests/test_layers.py).
"""
