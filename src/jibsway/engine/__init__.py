"""The simulation engine: compiled RK4 with the controller in the loop, and a DOP853 reference."""

from .result import SimulationResult, Status
from .simulate import simulate
from .system import CraneSystem, SimulationOptions, paper_reference

__all__ = [
    "CraneSystem",
    "SimulationOptions",
    "SimulationResult",
    "Status",
    "paper_reference",
    "simulate",
]
