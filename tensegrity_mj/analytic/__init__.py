"""The paper's analytic node model (Sec. II-A): point masses, spring-dampers, Radau.

``simulate(net, scenario, rtol=...) -> Trajectory``; the right-hand side and its Jacobian are
:class:`NodeModel`. The registry entry is :mod:`tensegrity_mj.backends`.
"""

from .model import NodeModel
from .solver import simulate

__all__ = ["NodeModel", "simulate"]
