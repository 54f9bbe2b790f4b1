"""mip: minimally-intrusive navigation in dense crowds.

The library lives in this package; every stage works on plain in-memory data and can be used
without the command line. Only :mod:`mipcli.log` knows MCAP and ROS message types;
:mod:`mipcli.pipeline` runs each stage over a log through it.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("mipcli")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
