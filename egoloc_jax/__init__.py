"""EgoLoc-JAX: zero-shot temporal interaction localization in egocentric RGB-D video."""

__version__ = "0.1.0"

__all__ = ["__version__"]
