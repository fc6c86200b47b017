"""dovsg: dynamic open-vocabulary 3-D scene graphs for long-term mobile manipulation."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("dovsg")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
