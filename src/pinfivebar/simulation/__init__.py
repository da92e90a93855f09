"""Simulation: one loop skeleton (``simulate``), its result, batches and gain sweeps."""

from .batch import simulate_batch
from .loop import simulate
from .result import SimulationResult, TrackingError

__all__ = ["SimulationResult", "TrackingError", "simulate", "simulate_batch"]
