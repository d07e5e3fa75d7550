"""jumpopt: trajectory optimization for the squat jump of a planar 3-DOF leg on an inclined plane."""

__version__ = "0.1.0"
