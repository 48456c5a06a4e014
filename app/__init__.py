"""HTTP layer of loopbend."""

__version__ = "0.1.0"
