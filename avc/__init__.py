"""avc: active vibration control of gear transmissions (the user's layer)."""

__version__ = "0.1.0"
