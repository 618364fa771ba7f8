"""Optics generation: the optical layout and the sensitivity matrix (ray tracer) with its cache."""
