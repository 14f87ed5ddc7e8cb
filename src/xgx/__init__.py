"""xgx: Exploitation-Guided Exploration for semantic embodied navigation."""

__version__ = "0.1.0"
