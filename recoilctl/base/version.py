"""The package version, in one place (read by setuptools and written into every record)."""

__version__ = "0.1.0"
