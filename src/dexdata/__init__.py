"""dexdata: a reproducible data engine for dexterous robot hands."""

__version__ = "0.1.0"
