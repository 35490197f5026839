"""Object models for the experiments: the Feeder stand-in and its polyhedron machinery."""

from .feeder import FEEDER_PROFILE, feeder
from .polyhedron import Polyhedron

__all__ = ["FEEDER_PROFILE", "Polyhedron", "feeder"]
