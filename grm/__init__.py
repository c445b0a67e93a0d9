"""grm: training data, training and evaluation for General Reward Models (Robo-Dopamine)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("grm")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"
