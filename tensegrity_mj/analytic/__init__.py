"""The paper's analytic node model (Sec. II-A): point masses, spring-dampers, Radau."""
from .model import HalfSpace, NodeModel, ground, wall

__all__ = ["HalfSpace", "NodeModel", "ground", "wall"]
