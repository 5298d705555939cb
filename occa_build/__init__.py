"""occa-build: minimal-surface strip installations as a reproducible, cached build."""

__version__ = "0.1.0"
