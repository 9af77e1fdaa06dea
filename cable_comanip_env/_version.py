"""The package version (a leaf module: every layer may import it)."""

__version__ = "0.3.0"
