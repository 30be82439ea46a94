"""Packings stage: harmonic soft spheres in a periodic box, minimised along a pressure ladder."""
