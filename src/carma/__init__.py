"""CARMA Platform v2 architecture in Python.

The package tree mirrors the seed architecture's layers; see docs/ARCHITECTURE.md.
"""

__version__ = "0.1.0"
