"""xview: UAV pose from cross-view geolocalization with satellite imagery."""

__version__ = "0.1.0"
