"""pourbench: a benchmark of trajectory generators for robotic pouring."""

__version__ = "0.1.0"
