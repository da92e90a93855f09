"""Simulation: one loop skeleton (``simulate``), its result, and gain sweeps."""

from .loop import simulate
from .result import SimulationResult, TrackingError

__all__ = ["SimulationResult", "TrackingError", "simulate"]
