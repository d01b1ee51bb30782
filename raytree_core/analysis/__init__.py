"""Measuring renders: image metrics and the mesh-size comparison (error against run time)."""
