"""occa-build: minimal-surface strip installations as a reproducible, cached build."""

from occa_build import numerics

numerics.pin()  # before anything loads numpy: the same arithmetic on every x86-64 machine

__version__ = "0.1.0"
