"""The package version, in the base floor so that every layer may name it."""

__version__ = "0.2.0"
