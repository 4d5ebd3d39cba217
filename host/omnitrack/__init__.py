"""omnitrack: gain synthesis, HIL bench and log tools for robust path tracking."""

__version__ = "0.1.0"
