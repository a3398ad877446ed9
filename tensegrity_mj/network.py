"""Node networks: the derived design both backends consume (tensegrity and prop-guard builders).

A :class:`Network` is built once from a spec by :func:`build_network` (``spec``, ``vehicle``), the
only builder, which reads nothing but the spec, and is the single source of truth for node
masses, members (rods and strings), bending joints, stiffness, damping, rest lengths and
propellers. The analytic node model, the MuJoCo generator, the stress analysis and the studies
all read it; none recomputes stiffness, masses or lengths on its own. What they read is a typed
field (``rod_segments``, ``mounts``, ``centre_straight_joints``, ``bending_factors``, ...);
``Network.info`` keeps only the builder's sizing record for reports.

Conventions (docs/conventions.md, "Frames", "Node numbering", "Member naming"): body frame =
design frame, thrust along +z; the quadcopter hangs on rods (4,5) and (6,7), split by quadcopter
nodes 12..15 into three short rods each, with bending joints (4,12,13) (12,13,5) (6,14,15)
(14,15,7).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from scipy.optimize import brentq

from . import geometry
from .errors import SpecError
from .spec import (
    DAMPING_KINDS,
    DEFAULT_MOUNT_DAMPING_RATIO,
    DEFAULT_MOUNT_OFFSET_M,
    JOINT_DAMPING_LAWS,
    MAX_BENDING_FACTOR,
    DampingSpec,
    Material,
    SafetySpec,
    StringLaw,
    VehicleSpec,
)


@dataclass(frozen=True, eq=False)
class Network:
    """A point-mass network (paper Sec. II-A, Fig. 2). Arrays are indexed by node, member or joint.

    Members are massless spring-dampers: rods two-sided (Eq. compression force), strings
    tension-only (Eq. tensile force) with damping both ways (Eq. for D_ij). Joints (b, m, e) are
    torsional spring-dampers at node m (Eqs. bendingMoment, bendingStiffness, bending_force_j).
    """

    name: str
    kind: str  # "tensegrity" or "prop_guard"
    x0_body: np.ndarray  # (N, 3) equilibrium node positions, body frame (m)
    mass: np.ndarray  # (N,) node masses (kg)
    members: np.ndarray  # (M, 2) node indices
    is_string: np.ndarray  # (M,) bool: tension-only string (else rod piece)
    rest_length: np.ndarray  # (M,) m
    stiffness: np.ndarray  # (M,) EA / L0, N/m
    damping: np.ndarray  # (M,) N s/m (spec.damping: paper 2 sqrt(k m_eq), or zeta 2 sqrt(k mu))
    area: np.ndarray  # (M,) m^2
    youngs_modulus: np.ndarray  # (M,) Pa
    second_moment: np.ndarray  # (M,) m^4 (rods; 0 for strings)
    outer_radius: np.ndarray  # (M,) m (rod outer radius or string radius)
    rod_id: np.ndarray  # (M,) which full rod a piece belongs to, -1 for strings
    member_names: tuple
    prestress_tension: np.ndarray  # (M,) member tension at equilibrium (N; rods negative)
    joints: np.ndarray  # (J, 3) node indices (b, m, e); the joint sits at m
    joint_rest_angle: np.ndarray  # (J,) interior rest angle at m (pi: straight)
    joint_stiffness: np.ndarray  # (J,) xi, N m / rad (already times bending_stiffness_factor)
    joint_damping: np.ndarray  # (J,) N m s / rad (already times bending_stiffness_factor)
    joint_radius: np.ndarray  # (J,) outer radius of the rod at the joint (m)
    joint_second_moment: np.ndarray  # (J,) m^4
    joint_names: tuple
    prop_nodes: np.ndarray  # (4,) nodes carrying the propellers
    prop_radius_m: float
    prop_handedness: np.ndarray  # (4,) +1 / -1
    face_nodes: np.ndarray | None  # (20, 3) shell faces for the exposure check (None: no shell)
    rod_material: Material
    string_material: Material | None
    safety: SafetySpec
    bending_stiffness_factor: float = 1.0
    buckling_length_rule: str = "full_rod"
    joint_damping_law: str = "bending_axis"
    """How straight joints damp (``bending.joint_damping_law``): "bending_axis" (the paper's
    M = xi theta + c theta_dot about the instantaneous bending axis; conserves angular momentum
    exactly) or "relative_rotation" (c times the whole relative angular velocity of the two short
    rods, perpendicular to the rod: what a damped ball joint, e.g. MuJoCo's, does; also damps a
    turning bending plane)."""
    string_damping_law: str = "paper"
    """How string dampers act (``spec.damping.string_law``): "paper" (D = c dL/dt, slack or not) or
    "cable" (only while taut, capped by the spring force; :data:`tensegrity_mj.spec.
    STRING_DAMPING_LAWS` gives the law). Both backends and the stress analysis read it."""
    string_law: StringLaw | None = None
    """The strings' tabulated material law (``shell.string_law = "catalog"``: the string
    material's ``[<material>.law]``); None: Table I's linear law T = K^s (L - L0). With a law,
    ``stiffness`` and ``youngs_modulus`` of a string are the curve's tangent at pre-tension (what
    the damping rules size with) and the elastic force is A sigma(eps, history) (forces.py)."""
    is_mount: np.ndarray | None = None
    """(M,) bool: compliant quadcopter mounts (``quadcopter.mount_stiffness_N_per_m``), two-sided
    spring-dampers that are neither rod nor string and that no design check reads; None: none."""
    mounts: Mounts | None = None
    """The compliant mounts' layout (the members ``is_mount``); None: none."""
    sizing: str = ""
    """How the design was sized: ``shell.sizing`` ("rods" or "propellers") for the tensegrity,
    "prop_guard" for the prop guard."""
    rod_length_m: float = math.nan
    """Length of one full rod (m): a shell rod, or one of the prop guard's tip-to-tip rods."""
    rod_segments: int | None = None
    """Rods as beams: the spec's count for this vehicle (``shell.rod_segments`` or
    ``shell.prop_guard_rod_segments``); None: the paper's layout."""
    bending_rule: str = "paper"
    """The joints' stiffness rule (:data:`JOINT_STIFFNESS_RULES`): "paper" (Eq.
    bendingStiffness, the paper's layout) or "voronoi" (rods as beams)."""
    centre_straight_joints: bool | None = None
    """The prop guard: True with one straight joint per rod at the centre (10 joints,
    ``bending.prop_guard_joints = 10``), False for the released code's 8; None: no prop guard."""
    damping_ratios: dict = field(default_factory=dict)
    """Per member kind ("strings", "rods", "joints"), what its ``[damping]`` choice gives
    (:class:`DampingRatios`); empty for a network not built from a spec."""
    spec: VehicleSpec | None = None
    """The spec the network was built from (``build_network``): every knob it was built with."""
    info: dict = field(default_factory=dict)
    """Provenance only: how the builder derived the design's numbers (the rod and string masses
    and radii, the mass split, the rest clearance of the propellers), written into reports by
    :meth:`summary`. No code branches on it; what code reads is a typed field above."""

    @property
    def n_nodes(self) -> int:
        return len(self.mass)

    @property
    def n_members(self) -> int:
        return len(self.members)

    @property
    def total_mass(self) -> float:
        return float(self.mass.sum())

    @property
    def rods(self) -> np.ndarray:
        """Rod pieces: the members that are neither strings nor mounts (a copy of the columns
        found once per network: the analysis asks a dozen times a case)."""
        return self._member_columns[0].copy()

    @property
    def strings(self) -> np.ndarray:
        return self._member_columns[1].copy()

    @cached_property
    def _member_columns(self) -> tuple[np.ndarray, np.ndarray]:
        """(rod pieces, strings) of :attr:`rods` and :attr:`strings`, found once (the network's
        arrays are not changed after it is built; a ``dataclasses.replace`` copy finds its own)."""
        rods = ~self.is_string if self.is_mount is None else ~self.is_string & ~self.is_mount
        return np.flatnonzero(rods), np.flatnonzero(self.is_string)

    @property
    def buckling_length(self) -> np.ndarray:
        """Effective Euler buckling length per member (m); inf for strings.

        ``buckling_length_rule = "full_rod"`` (default): a rod piece buckles with its whole rod (the
        sum of the rest lengths of the pieces with its ``rod_id``): the tube is continuous through
        the quadcopter nodes and held only at its ends. ``"piece"``: the piece's own rest length,
        the literal reading of Eq. RodBucklingLimit with L^r_ij of a short rod (far less
        conservative).
        """
        if self.buckling_length_rule == "piece":
            length = self.rest_length.copy()
        else:
            rod_ids = np.where(self.is_string, -1, self.rod_id)
            totals = {
                int(k): float(self.rest_length[rod_ids == k].sum())
                for k in np.unique(rod_ids[rod_ids >= 0])
            }
            length = np.array([totals.get(int(k), np.inf) for k in rod_ids])
        return np.where(self.is_string, np.inf, length)

    @property
    def buckling_stress(self) -> np.ndarray:
        """Euler buckling stress per member, pi^2 E I / (A L_b^2) (Eq. RodBucklingLimit), Pa; inf
        for strings. L_b from :attr:`buckling_length`. A copy of the values found once per
        network (every report's rod check reads them)."""
        return self._buckling_stress.copy()

    @cached_property
    def _buckling_stress(self) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (
                math.pi**2
                * self.youngs_modulus
                * self.second_moment
                / (self.area * self.buckling_length**2)
            )
        return np.where(self.is_string, np.inf, s)

    @property
    def joint_material_stiffness(self) -> np.ndarray:
        """The joints' own xi = E I / L_ik (Eq. bendingStiffness), N m / rad, without the
        ``bending_stiffness_factor``: what the rod's curvature and hence its elastic bending stress
        follow, whatever stiffness the simulation gave the joint."""
        return self.joint_stiffness / self.bending_stiffness_factor

    @property
    def bending_factors(self) -> dict:
        """Both vehicles' bending factors of the spec the network was built from (every report
        records them, ``bending.*``); a network without a spec: its own factor."""
        if self.spec is None:
            return {self.kind: self.bending_stiffness_factor}
        return self.spec.bending.factors()

    def with_bending_stiffness_factor(self, factor: float) -> "Network":
        """The same network with joint stiffness and damping scaled to ``factor`` x the design's
        (and its spec saying so, so the reports record it)."""
        check_bending_factor(factor)
        scale = factor / self.bending_stiffness_factor
        spec = self.spec
        if spec is not None:
            key = {"prop_guard": "prop_guard_bending_factor"}.get(
                self.kind, "bending_stiffness_factor"
            )
            spec = spec.with_bending(**{key: float(factor)})
        return replace(
            self,
            joint_stiffness=self.joint_stiffness * scale,
            joint_damping=self.joint_damping * scale,
            bending_stiffness_factor=float(factor),
            spec=spec,
        )

    def with_joint_damping_law(self, law: str) -> "Network":
        """The same network with the other joint damping law (see ``joint_damping_law``), its
        spec saying so."""
        if law not in JOINT_DAMPING_LAWS:
            raise ValueError(
                f"joint_damping_law = {law!r} is unknown; allowed: {', '.join(JOINT_DAMPING_LAWS)}"
            )
        spec = None if self.spec is None else self.spec.with_bending(joint_damping_law=law)
        return replace(self, joint_damping_law=law, spec=spec)

    def member_lengths(self, x: np.ndarray) -> np.ndarray:
        """Member lengths for node positions x (..., N, 3)."""
        m = self.members  # np.take: the same elements as x[..., m, :], much faster on long arrays
        d = np.take(x, m[:, 1], axis=-2) - np.take(x, m[:, 0], axis=-2)
        return geometry.norm3(d)  # np.linalg.norm's bits, cheaper on long trajectories

    def summary(self) -> dict:
        """Key design numbers, for reports."""
        rods, strings = self.rods, self.strings
        out = {
            "kind": self.kind,
            "nodes": self.n_nodes,
            "rod_pieces": int(len(rods)),
            "strings": int(len(strings)),
            "joints": int(len(self.joints)),
            "total_mass_kg": self.total_mass,
            "bending_stiffness_factor": self.bending_stiffness_factor,
            "rod_area_m2": float(self.area[rods[0]]),
            "rod_outer_radius_m": float(self.outer_radius[rods[0]]),
            "rod_piece_stiffness_N_per_m": [
                float(k) for k in np.unique(np.round(self.stiffness[rods], 3))
            ],
            "joint_stiffness_Nm_per_rad": [
                float(k) for k in np.unique(np.round(self.joint_stiffness, 6))
            ],
        }
        if len(strings):
            out.update(
                string_area_m2=float(self.area[strings[0]]),
                string_stiffness_N_per_m=float(self.stiffness[strings].mean()),
                pretension_N=float(self.prestress_tension[strings].mean()),
            )
        record = {
            "sizing": self.sizing,
            "rod_length_m": self.rod_length_m,
            "rod_segments": self.rod_segments,
            "bending_rule": self.bending_rule,
            "bending_factors": self.bending_factors,
            **self.info,
        }
        if self.mounts is not None:
            record["mounts"] = self.mounts.to_dict()
        if self.centre_straight_joints is not None:
            record["centre_straight_joints"] = self.centre_straight_joints
        if self.damping_ratios:
            record["damping"] = self.damping_record()
        if self.joint_damping_law != "bending_axis":  # absent at the paper's law: reports keep keys
            record["joint_damping_law"] = self.joint_damping_law
        out.update({k: record.pop(k) for k in _SUMMARY_ORDER if k in record})
        out.update(record)
        return out

    def damping_record(self) -> dict:
        """:attr:`damping_ratios` as the reports write them (``design.damping``)."""
        return {kind: r.to_dict() for kind, r in self.damping_ratios.items()}


_SUMMARY_ORDER = (
    "sizing",
    "rod_length_m",
    "rod_mass_kg",
    "string_mass_kg",
    "rest_prop_clearance_m",
    "rod_outer_radius_m",
    "rod_inner_radius_m",
    "string_radius_m",
    "rod_mass_share_kg",
    "string_mass_share_kg",
    "mounts",
    "centre_straight_joints",
    "rod_segments",
    "bending_rule",
    "damping",
    "shell_mass_kg",
    "quadcopter_mass_kg",
    "rod_string_force_ratio",
    "bending_factors",
)
"""The order of the design record in :meth:`Network.summary` (reports keep their layout)."""


@dataclass(frozen=True)
class DampingRatios:
    """What one member kind's ``[damping]`` choice gives a network: the choice, its zeta (None:
    the paper's rule) and, as (min, max) over the kind's members or joints, the damping ratio
    c / c_crit the network has and the one the paper's rule would give, against true critical
    damping (members: 2 sqrt(k mu); joints: 2 sqrt(xi J_eff), xi before any bending factor)."""

    choice: str | float
    zeta: float | None
    damping_ratio: tuple
    paper_rule_ratio: tuple
    law: str | None = None
    """Strings: the string damping law (``damping.string_law``); None for rods and joints."""

    def to_dict(self) -> dict:
        return {
            "choice": self.choice,
            **({"law": self.law} if self.law is not None else {}),
            "zeta": self.zeta,
            "damping_ratio": list(self.damping_ratio),
            "paper_rule_ratio": list(self.paper_rule_ratio),
        }


@dataclass(frozen=True)
class Mounts:
    """The compliant quadcopter mounts of a network (``quadcopter.mount_*``,
    :func:`compliant_mounts`)."""

    stiffness_N_per_m: float
    mounted_mass_kg: float
    offset_m: float
    damping_ratio: float
    nodes: tuple
    """The four mounted-mass nodes, one below each quadcopter node."""

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "nodes": list(self.nodes)}


JOINT_STIFFNESS_RULES = ("paper", "voronoi")
"""Bending stiffness of a joint: "paper" E I / (l_1 + l_2) (Eq. bendingStiffness, the default
layout); "voronoi" E I / l_v, l_v = (l_1 + l_2) / 2 (discrete elastic rod, rods as beams)."""


# --------------------------------------------------------------------------------------------
# Shared helpers
# --------------------------------------------------------------------------------------------


def check_bending_factor(factor: float, name: str = "bending_stiffness_factor") -> float:
    """Validate a bending factor (``name`` says which): a finite number in (0, 1000]."""
    if isinstance(factor, bool) or not (
        isinstance(factor, (int, float))
        and math.isfinite(factor)
        and 0 < factor <= MAX_BENDING_FACTOR
    ):
        raise ValueError(
            f"{name} = {factor!r} is out of range; allowed (0, {MAX_BENDING_FACTOR:g}]"
        )
    return float(factor)


def tube_second_moment(r_outer: float, r_inner: float = 0.0) -> float:
    """Second moment of area of a tube, pi (r_o^4 - r_i^4) / 4 (m^4)."""
    return math.pi * (r_outer**4 - r_inner**4) / 4.0


def critical_member_damping(
    stiffness: np.ndarray, mass: np.ndarray, members: np.ndarray
) -> np.ndarray:
    """The paper's rule (``damping = "paper"``): c = 2 sqrt(k m_eq), m_eq the mean of the two end
    masses (docs/conventions.md, "Damping").

    Not critical damping of the member: a spring k between free masses m1, m2 oscillates with the
    reduced mass mu = m1 m2 / (m1 + m2), so this is sqrt(m_eq / mu) = (m1 + m2) / sqrt(2 m1 m2)
    times :func:`member_critical_damping`: sqrt 2 for equal ends, 2.92 for a 4.2 g shell node on a
    62.5 g quadcopter node. Kept as the default so the paper's numbers stay reproducible.
    """
    m_eq = 0.5 * (mass[members[:, 0]] + mass[members[:, 1]])
    return 2.0 * np.sqrt(stiffness * m_eq)


def member_critical_damping(
    stiffness: np.ndarray, mass: np.ndarray, members: np.ndarray
) -> np.ndarray:
    """True critical damping of each member as a two-body oscillator, c_crit = 2 sqrt(k mu) (N s/m).

    mu = m1 m2 / (m1 + m2) is the reduced mass of the member's end nodes: for the spring alone
    between the free masses the stretch s obeys s'' + c s' / mu + k s / mu = 0, so c = zeta c_crit
    gives that mode the damping ratio zeta exactly. In the assembled network the members couple and
    no mode is a single member's, but zeta is then the ratio each member's damper carries.
    """
    m1, m2 = mass[members[:, 0]], mass[members[:, 1]]
    return 2.0 * np.sqrt(stiffness * (m1 * m2 / (m1 + m2)))


def member_damping(
    stiffness: np.ndarray,
    mass: np.ndarray,
    members: np.ndarray,
    is_string: np.ndarray,
    strings: float | None = None,
    rods: float | None = None,
) -> np.ndarray:
    """Member damping c (N s/m) per kind: ``None`` is the paper's rule
    (:func:`critical_member_damping`), a number zeta gives zeta x :func:`member_critical_damping`.
    ``strings`` applies to the strings, ``rods`` to the rod pieces. With both ``None`` the result
    is the paper rule's array unchanged."""
    paper = critical_member_damping(stiffness, mass, members)
    if strings is None and rods is None:
        return paper
    crit = member_critical_damping(stiffness, mass, members)
    c_s = paper if strings is None else float(strings) * crit
    c_r = paper if rods is None else float(rods) * crit
    return np.where(is_string, c_s, c_r)


def joint_effective_inertia(x0: np.ndarray, mass: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """Effective inertia (kg m^2) of each joint's angle phi as a coordinate of
    its free three-body system.

    For a joint (b, m, e) with pieces u = x_b - x_m (length l1) and w = x_e - x_m (length l2) at the
    rest geometry, J_eff = 1 / sum_i |grad_i phi|^2 / m_i: the kinetic energy of the cheapest motion
    with phi_dot = 1 (the mass-weighted gradient is the direction a force on phi moves the bodies).
    |grad_b phi| = 1 / l1, |grad_e phi| = 1 / l2 (perpendicular to the pieces, in the joint's plane)
    and grad_m = -(grad_b + grad_e), so |grad_m|^2 = 1/l1^2 + 1/l2^2 - 2 cos(phi0) / (l1 l2):
    (1/l1 + 1/l2)^2 for a straight joint (phi0 = pi, the same for bending in any plane through the
    rod, so no plane is needed), 1/l1^2 + 1/l2^2 for the prop guard's right-angle joints.
    """
    b, m, e = joints.T
    u, w = x0[b] - x0[m], x0[e] - x0[m]
    l1, l2 = np.linalg.norm(u, axis=1), np.linalg.norm(w, axis=1)
    cos0 = np.clip(np.einsum("ij,ij->i", u, w) / (l1 * l2), -1.0, 1.0)
    grad_m2 = 1.0 / l1**2 + 1.0 / l2**2 - 2.0 * cos0 / (l1 * l2)
    return 1.0 / (1.0 / (mass[b] * l1**2) + 1.0 / (mass[e] * l2**2) + grad_m2 / mass[m])


def _paper_joint_inertia(x0: np.ndarray, mass: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """The paper rule's J_eq = (m_b l_bm^2 + m_e l_me^2) / 2 (kg m^2)."""
    b, m, e = joints.T
    l_bm = np.linalg.norm(x0[b] - x0[m], axis=1)
    l_me = np.linalg.norm(x0[e] - x0[m], axis=1)
    return 0.5 * (mass[b] * l_bm**2 + mass[e] * l_me**2)


def joint_bending(
    x0: np.ndarray,
    mass: np.ndarray,
    joints: np.ndarray,
    youngs: float,
    second_moment: np.ndarray,
    zeta: float | None = None,
    shared_node: int | None = None,
    rule: str = "paper",
) -> tuple[np.ndarray, np.ndarray]:
    """Joint stiffness xi = E I / (l_bm + l_me) (Eq. bendingStiffness) and damping c.

    ``rule = "voronoi"`` (rods as beams, ``shell.rod_segments``): the discrete-elastic-rod
    stiffness xi = E I / l_v with the joint's Voronoi length l_v = (l_bm + l_me) / 2, i.e. twice
    Eq. bendingStiffness. A chain of pieces then has the curvature theta / l_v at each interior
    node, and its energy sum xi theta^2 / 2 = sum E I kappa^2 l_v / 2 is the beam's bending energy
    (docs/beams.md).

    ``zeta = None`` (``damping = "paper"``): the paper's rule c = 2 sqrt(xi J_eq),
    J_eq = (m_b l_bm^2 + m_e l_me^2) / 2 (the end masses about the joint node held fixed; it ignores
    that the joint node moves too, so it is 2.6-3 x the joint's true critical damping on the
    tensegrities). A number zeta: c = 2 zeta sqrt(xi J_eff), J_eff from
    :func:`joint_effective_inertia`: for the joint spring alone on its three free nodes the bending
    mode then has damping ratio exactly zeta (phi'' + c phi' / J_eff + xi phi / J_eff = 0 along the
    mass-weighted gradient). Both use the joint's own xi; a ``bending_stiffness_factor`` F later
    scales xi and c alike (so the ratio against the scaled stiffness is sqrt(F) zeta).

    ``shared_node`` (numeric zeta only): every joint at that node gets the smallest c among them.
    The prop guard's six centre joints share its centre node, and MuJoCo's star equivalent of them
    (``mjcf.generator.star_centre``) needs equal c; the smallest keeps every centre joint at or
    below zeta (the straight ones exactly zeta, the right-angle ones about 0.73 zeta on Table I).
    """
    b, m, e = joints.T
    l_bm = np.linalg.norm(x0[b] - x0[m], axis=1)
    l_me = np.linalg.norm(x0[e] - x0[m], axis=1)
    if rule not in JOINT_STIFFNESS_RULES:
        raise ValueError(f"rule = {rule!r} is unknown; allowed: {', '.join(JOINT_STIFFNESS_RULES)}")
    xi = youngs * second_moment / (l_bm + l_me)
    if rule == "voronoi":
        xi = 2.0 * xi
    if zeta is None:
        return xi, 2.0 * np.sqrt(xi * _paper_joint_inertia(x0, mass, joints))
    c = 2.0 * float(zeta) * np.sqrt(xi * joint_effective_inertia(x0, mass, joints))
    if shared_node is not None:
        at = m == shared_node
        if at.any():
            c = np.where(at, c[at].min(), c)
    return xi, c


def damping_ratios(
    choices: DampingSpec, rod_material: Material, string_material: Material | None = None
) -> dict:
    """The damping ratio zeta per kind ("strings", "rods", "joints") of a spec's ``[damping]``
    choices: None for "paper", the catalog ``damping_ratio`` for "material" (strings: the string
    material; rods and joints: the rod material), else the number itself."""
    materials = {"strings": string_material, "rods": rod_material, "joints": rod_material}
    out = {}
    for kind in DAMPING_KINDS:
        choice = getattr(choices, kind)
        if choice == "paper":
            out[kind] = None
        elif choice == "material":
            mat = materials[kind]
            out[kind] = None if mat is None else float(mat.damping_ratio)
        else:
            out[kind] = float(choice)
    return out


def damping_info(
    choices: DampingSpec,
    zetas: dict,
    stiffness: np.ndarray,
    mass: np.ndarray,
    members: np.ndarray,
    is_string: np.ndarray,
    damping: np.ndarray,
    x0: np.ndarray,
    joints: np.ndarray,
    joint_xi: np.ndarray,
    joint_c: np.ndarray,
) -> dict:
    """``Network.damping_ratios``: per kind present, a :class:`DampingRatios` (the choice, its
    zeta and the [min, max] damping ratios the network and the paper's rule give)."""

    def span(v):
        return (float(v.min()), float(v.max()))

    crit = member_critical_damping(stiffness, mass, members)
    paper = critical_member_damping(stiffness, mass, members)
    out: dict = {}
    for kind, sel in (("strings", is_string), ("rods", ~is_string)):
        if sel.any():
            out[kind] = DampingRatios(
                choice=getattr(choices, kind),
                zeta=zetas[kind],
                damping_ratio=span(damping[sel] / crit[sel]),
                paper_rule_ratio=span(paper[sel] / crit[sel]),
                law=choices.string_law if kind == "strings" else None,
            )
    if len(joints):
        j_crit = 2.0 * np.sqrt(joint_xi * joint_effective_inertia(x0, mass, joints))
        j_paper = 2.0 * np.sqrt(joint_xi * _paper_joint_inertia(x0, mass, joints))
        out["joints"] = DampingRatios(
            choice=choices.joints,
            zeta=zetas["joints"],
            damping_ratio=span(joint_c / j_crit),
            paper_rule_ratio=span(j_paper / j_crit),
        )
    return out


def _interior_angle(x: np.ndarray, joints: np.ndarray) -> np.ndarray:
    u = x[joints[:, 0]] - x[joints[:, 1]]
    w = x[joints[:, 2]] - x[joints[:, 1]]
    return np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))


# --------------------------------------------------------------------------------------------
# Rods as beams: subdivided chains
# --------------------------------------------------------------------------------------------


def subdivide_chains(
    x: np.ndarray, chains: list, n_segments: int, rod_lengths: list
) -> tuple[np.ndarray, list]:
    """Split every rod into at least ``n_segments`` pieces, keeping its existing nodes.

    Args:
        x: (N, 3) node positions.
        chains: per rod, its node indices in order along it (the nodes that must stay: rod ends,
            quadcopter nodes, the prop guard's motors and centre).
        n_segments: the smallest number of pieces per rod.
        rod_lengths: per chain, the length the count refers to (a full rod; for the prop guard's
            arms, the tip-to-tip rod an arm is half of).

    Returns:
        (positions, chains): existing nodes keep their indices, new interior nodes are appended
        chain by chain. Each stretch between kept nodes of length l gets ceil(n l / L) equal
        pieces, so no piece is longer than L / n and the kept nodes stay where they were.
    """
    pts = [np.asarray(p, float) for p in x]
    out = []
    for chain, rod_len in zip(chains, rod_lengths):
        new = [int(chain[0])]
        for a, b in zip(chain[:-1], chain[1:]):
            seg = float(np.linalg.norm(x[b] - x[a]))
            n_k = max(1, math.ceil(n_segments * seg / rod_len - 1e-9))
            for j in range(1, n_k):
                pts.append(x[a] + (x[b] - x[a]) * (j / n_k))
                new.append(len(pts) - 1)
            new.append(int(b))
        out.append(new)
    return np.vstack(pts), out


def chain_joints(chains: list) -> np.ndarray:
    """(J, 3) bending joints (b, m, e): one at every interior node of every chain, in order."""
    joints = [
        (int(c[i - 1]), int(c[i]), int(c[i + 1])) for c in chains for i in range(1, len(c) - 1)
    ]
    return np.array(joints, dtype=int).reshape(-1, 3)


def chain_masses(x: np.ndarray, chains: list, chain_mass: list) -> np.ndarray:
    """(N,) node masses of chains whose masses are spread uniformly along their length: each piece
    carries its length's share of its chain's mass, half at each end node (lumped-mass beam)."""
    mass = np.zeros(len(x))
    for chain, m_chain in zip(chains, chain_mass):
        c = np.asarray(chain)
        seg = np.linalg.norm(x[c[1:]] - x[c[:-1]], axis=1)
        piece = m_chain * seg / seg.sum()
        np.add.at(mass, c[:-1], 0.5 * piece)
        np.add.at(mass, c[1:], 0.5 * piece)
    return mass


# --------------------------------------------------------------------------------------------
# Tensegrity builder
# --------------------------------------------------------------------------------------------

QUAD_NODES = (12, 13, 14, 15)
TENSEGRITY_JOINTS = np.array([(4, 12, 13), (12, 13, 5), (6, 14, 15), (14, 15, 7)])


def _shell_with_quad_nodes(rod_length: float, prop_offset: float) -> np.ndarray:
    """Shell nodes plus quadcopter nodes at +- prop_offset from the midpoints of
    rods (4,5), (6,7)."""
    x = geometry.shell_nodes(rod_length)
    quad = []
    for a, b in (geometry.RODS[2], geometry.RODS[3]):
        mid = 0.5 * (x[a] + x[b])
        axis = (x[b] - x[a]) / np.linalg.norm(x[b] - x[a])
        quad += [mid - prop_offset * axis, mid + prop_offset * axis]
    return np.vstack([x, quad])


def prop_centre_plane_distance(rod_length: float, prop_offset: float) -> float:
    """Smallest distance of a propeller centre (quadcopter node) from any face plane (m)."""
    x = _shell_with_quad_nodes(rod_length, prop_offset)
    return float(geometry.face_plane_distances(x[12:16], x[:12]).min())


def prop_disc_clearance(rod_length: float, prop_offset: float, prop_radius: float) -> float:
    """Smallest clearance of a propeller disc inside the face planes at rest (m; negative: a tip
    reaches past a plane), the quantity the exposure check and the rest-clearance refusal
    measure (``geometry.disc_face_clearance``), for rods of ``rod_length``."""
    x = _shell_with_quad_nodes(rod_length, prop_offset)
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    return float(geometry.disc_face_clearance(x[12:16], normals, prop_radius, x[:12]).min())


def size_shell_for_clearance(prop_radius: float, prop_offset: float, clearance_m: float) -> float:
    """Smallest rod length whose propeller discs sit ``clearance_m`` inside every face plane at
    rest (:func:`prop_disc_clearance`; the sizing route of :func:`size_shell_from_propellers`
    measured on the discs, with a clearance). The clearance grows with the rod length, so the
    root is bracketed from the shortest rods that hold the quadcopter nodes upward."""
    f = lambda length: prop_disc_clearance(length, prop_offset, prop_radius) - clearance_m  # noqa: E731
    lo = 2.0 * prop_offset + 1e-9
    hi = 10.0 * (prop_radius + prop_offset + abs(clearance_m))
    while f(hi) < 0:
        hi *= 2
    return brentq(f, lo, hi, xtol=1e-12) if f(lo) < 0 else lo


def size_shell_from_propellers(prop_radius: float, prop_offset: float | None = None) -> float:
    """Smallest rod length for which every propeller centre lies one prop radius from the nearest
    face plane (docs/conventions.md, "Parameter sets", Table I; for node 12 the limiting face is
    (0, 2, 4))."""
    offset = prop_radius if prop_offset is None else prop_offset
    f = lambda length: prop_centre_plane_distance(length, offset) - prop_radius  # noqa: E731
    hi = 10 * (prop_radius + offset)
    while f(hi) < 0:
        hi *= 2
    return brentq(f, 2.0 * offset + 1e-9, hi, xtol=1e-12)


@dataclass(frozen=True)
class _ShellSize:
    """The tensegrity's size and cross-sections (first stage of :func:`_build_tensegrity`)."""

    length: float  # rod length (m)
    x: np.ndarray  # (16, 3) shell and quadcopter nodes, body frame (m)
    r_o: float  # rod outer, inner and string radius (m)
    r_i: float
    r_s: float
    a_rod: float  # rod and string cross-section (m^2)
    a_str: float
    record: dict  # what Network.info keeps of it


def _size_shell(spec: VehicleSpec) -> _ShellSize:
    """Rod length and cross-sections by the spec's sizing route: given rods (with the propeller
    clearance checked at rest) or the smallest shell around the propellers, its mass budget split
    between rods and strings by ``rod_string_mass_ratio``."""
    sh, q = spec.shell, spec.quadcopter
    offset = q.prop_node_offset_m
    if sh.sizing == "propellers":
        length = size_shell_from_propellers(q.prop_radius_m, offset)
    else:
        length = sh.rod_length_m
    if offset >= 0.5 * length:
        raise SpecError(
            f"{spec.source}: quadcopter.prop_node_offset_m = {offset:g} m puts the quadcopter "
            f"nodes off the {length:g} m rods; allowed (0, {0.5 * length:g}) m"
        )
    x = _shell_with_quad_nodes(length, offset)
    string_len = np.linalg.norm(x[geometry.STRINGS[:, 1]] - x[geometry.STRINGS[:, 0]], axis=1)
    rho_r, rho_s = sh.rod_material.density_kg_m3, sh.string_material.density_kg_m3
    if sh.sizing == "propellers":
        g = sh.rod_string_mass_ratio
        rod_mass = sh.mass_kg * g / (1.0 + g) / 6.0
        string_mass = sh.mass_kg / (1.0 + g) / 24.0
        a_rod = rod_mass / (rho_r * length)
        a_str = string_mass / (rho_s * string_len[0])
        r_o, r_i = math.sqrt(a_rod / math.pi), 0.0
        r_s = math.sqrt(a_str / math.pi)
        record = {"rod_mass_kg": rod_mass, "string_mass_kg": string_mass}
    else:
        r_o, r_i, r_s = sh.rod_outer_radius_m, sh.rod_inner_radius_m, sh.string_radius_m
        a_rod = math.pi * (r_o**2 - r_i**2)
        a_str = math.pi * r_s**2
        record = {
            "rod_mass_kg": a_rod * length * rho_r,
            "string_mass_kg": a_str * string_len[0] * rho_s,
            "rest_prop_clearance_m": _rest_prop_clearance(spec, x, length),
        }
    record.update(rod_inner_radius_m=r_i, string_radius_m=r_s)
    return _ShellSize(length, x, r_o, r_i, r_s, a_rod, a_str, record)


def _rest_prop_clearance(spec: VehicleSpec, x: np.ndarray, length: float) -> float:
    """The smallest clearance of a propeller disc inside the shell at rest (m); below the spec's
    ``safety.min_prop_clearance_m`` the design is refused."""
    q = spec.quadcopter
    clear = geometry.disc_face_clearance(
        x[12:16], np.tile([0.0, 0.0, 1.0], (4, 1)), q.prop_radius_m, x[:12]
    )
    limit = spec.safety.min_prop_clearance_m
    if clear.min() < limit:
        p, f = np.unravel_index(np.argmin(clear), clear.shape)
        raise SpecError(
            f"{spec.source}: quadcopter.prop_diameter_m = {q.prop_diameter_m:g} m does not fit "
            f"inside the shell: propeller {p}'s disc "
            + (
                f"reaches {-clear[p, f] * 1e3:.1f} mm past"
                if clear[p, f] < 0
                else f"is only {clear[p, f] * 1e3:.1f} mm inside"
            )
            + f" face {f}'s plane at rest, below "
            f"safety.min_prop_clearance_m = {limit * 1e3:g} mm (shell.rod_length_m = "
            f"{length:g} m, quadcopter.prop_node_offset_m = {q.prop_node_offset_m:g} m); use a "
            "smaller propeller, longer rods or another offset"
        )
    return float(clear.min())


def _tensegrity_chains(x: np.ndarray, length: float, segments: int | None):
    """Each rod as a chain of nodes: the paper's layout (4 plain rods, the quadcopter rods split
    at the quadcopter nodes), or every rod subdivided (rods as beams, ``shell.rod_segments``).
    Returns (x, chains) with the new nodes appended."""
    chains = [
        [4, 12, 13, 5]
        if k == geometry.QUAD_RODS[0]
        else [6, 14, 15, 7]
        if k == geometry.QUAD_RODS[1]
        else [int(a), int(b)]
        for k, (a, b) in enumerate(geometry.RODS)
    ]
    if segments is not None:
        x, chains = subdivide_chains(x, chains, segments, [length] * len(chains))
    return x, chains


def _pretension(spec: VehicleSpec, shell: _ShellSize, x, members, is_string, rod_ids):
    """Members pre-tensioned so the shell starts in equilibrium: tensions from the null space of
    the shell's equilibrium matrix (rod / string = sqrt 6), rest lengths and stiffness EA / L0.
    Returns (tension, youngs, area, rest length, stiffness, rod/string force ratio)."""
    sh = spec.shell
    n_s = int(is_string.sum())
    n_r = len(members) - n_s
    length_now = np.linalg.norm(x[members[:, 1]] - x[members[:, 0]], axis=1)
    rod_ratio, string_ratio = geometry.self_stress(shell.x[:12])
    tension = np.r_[sh.pretension_N * string_ratio, -sh.pretension_N * rod_ratio[np.array(rod_ids)]]
    youngs = np.r_[
        np.full(n_s, sh.string_material.youngs_modulus_Pa),
        np.full(n_r, sh.rod_material.youngs_modulus_Pa),
    ]
    area = np.r_[np.full(n_s, shell.a_str), np.full(n_r, shell.a_rod)]
    ea = youngs * area
    if np.any(-tension[~is_string] >= ea[~is_string]):
        raise SpecError(
            f"{spec.source}: shell.pretension_N = {sh.pretension_N:g} N crushes the rods (EA = "
            f"{ea[~is_string][0]:.3g} N); allowed [0, {ea[~is_string][0] / rod_ratio.max():.3g}) N"
        )
    # T = EA (L - L0) / L0  ->  L0 = L EA / (EA + T), for strings (T > 0) and rods (T < 0) alike.
    rest = length_now * ea / (ea + tension)
    stiffness = ea / rest
    if sh.string_law == "catalog":  # strings on their tabulated law: L0 from the curve's inverse
        law = sh.string_material.law
        eps = np.array([law.strain_at(t / a) for t, a in zip(tension[:n_s], area[:n_s])])
        rest[:n_s] = length_now[:n_s] / (1.0 + eps)
        youngs[:n_s] = [law.tangent_at(e) for e in eps]  # the tangent modulus at pre-tension
        stiffness[:n_s] = youngs[:n_s] * area[:n_s] / rest[:n_s]
    return tension, youngs, area, rest, stiffness, float(rod_ratio.mean())


def _tensegrity_masses(spec: VehicleSpec, shell: _ShellSize, x, chains) -> tuple:
    """Node masses: the paper's m_s / 12 per shell node and m_q / 4 per quadcopter node; as beams
    the shell budget m_s split between rods and strings as their dimensions weigh, each rod's
    share spread along it (half of every piece to each of its ends), the strings' share at the
    rod ends where they attach. Returns (mass, the mass split's record)."""
    sh, q = spec.shell, spec.quadcopter
    if sh.rod_segments is None:
        return np.r_[np.full(12, sh.mass_kg / 12.0), np.full(4, q.mass_kg / 4.0)], {}
    rod_phys = 6.0 * float(shell.record["rod_mass_kg"])
    string_phys = 24.0 * float(shell.record["string_mass_kg"])
    rod_share = sh.mass_kg * rod_phys / (rod_phys + string_phys)
    mass = np.zeros(len(x))
    mass[:12] += (sh.mass_kg - rod_share) / 12.0
    mass[12:16] += q.mass_kg / 4.0
    mass += chain_masses(x, chains, [rod_share / 6.0] * len(chains))
    return mass, {"rod_mass_share_kg": rod_share, "string_mass_share_kg": sh.mass_kg - rod_share}


def clamped_second_moment(
    spec: VehicleSpec, x: np.ndarray, chains: list, joints: np.ndarray, i_rod: float
) -> np.ndarray:
    """(J,) the second moment each joint bends with: the tube's, or over the clamped length of the
    quadcopter rods (``quadcopter.clamp_bending_stiffness_N_m2`` and ``clamp_length_m``, rods as
    beams only) the tube's plus the clamped parts' E I in tube-modulus units, I + EI_c / E_rod.

    The battery and motor mounts bend with the rod (a composite section: a plane section stays
    plane), so the clamped stretch is stiffer and its joints take more moment for a given
    curvature; the joint-node stress M r / I then stays the tube's own E r kappa (stress.py), since
    M and I grow together. A joint is clamped when its node lies within half the clamped length of
    its quadcopter rod's midpoint. The paper's lumped layout has no node inside that length but the
    quadcopter nodes themselves and ignores the clamp."""
    q = spec.quadcopter
    out = np.full(len(joints), i_rod)
    if q.clamp_bending_stiffness_N_m2 is None or spec.shell.rod_segments is None:
        return out
    added = q.clamp_bending_stiffness_N_m2 / spec.shell.rod_material.youngs_modulus_Pa
    half = 0.5 * q.clamp_length_m
    quad = set(QUAD_NODES)
    for chain in chains:
        if not quad & set(chain):
            continue
        mid = 0.5 * (x[chain[0]] + x[chain[-1]])
        for k, (_, m, _) in enumerate(joints):
            if m in chain and np.linalg.norm(x[m] - mid) <= half + 1e-12:
                out[k] = i_rod + added
    return out


def _build_tensegrity(spec: VehicleSpec) -> Network:
    """The tensegrity node network of a spec (both sizing routes of the paper's code): in the
    paper's layout 16 nodes, 24 strings, 10 rod pieces and 4 joints, pre-tensioned so the shell
    starts in equilibrium; the joints' stiffness and damping times ``bending.
    bending_stiffness_factor`` (1 = the paper's equations; 16 = what the paper's released
    collision code effectively simulates)."""
    sh, q = spec.shell, spec.quadcopter
    factor = spec.bending.bending_stiffness_factor
    shell = _size_shell(spec)
    r_o, r_s = shell.r_o, shell.r_s
    i_rod = tube_second_moment(r_o, shell.r_i)
    segments = sh.rod_segments
    rule = "paper" if segments is None else "voronoi"
    x, chains = _tensegrity_chains(shell.x, shell.length, segments)

    # Members: 24 strings, then the rod pieces chain by chain.
    pieces = [(k, i, j) for k, c in enumerate(chains) for i, j in zip(c[:-1], c[1:])]
    rod_ids = [k for k, _, _ in pieces]
    members = np.vstack([geometry.STRINGS, np.array([(i, j) for _, i, j in pieces])])
    n_s, n_r = len(geometry.STRINGS), len(pieces)
    is_string = np.r_[np.ones(n_s, bool), np.zeros(n_r, bool)]
    names = tuple(
        [f"string_{i}_{j}" for i, j in geometry.STRINGS] + [f"rod{k}_{i}_{j}" for k, i, j in pieces]
    )
    joints = chain_joints(chains)
    tension, youngs, area, rest, stiffness, force_ratio = _pretension(
        spec, shell, x, members, is_string, rod_ids
    )
    mass, shares = _tensegrity_masses(spec, shell, x, chains)
    mounts = None
    if q.mount_stiffness_N_per_m is not None:  # part of the quadcopter on compliant mounts
        mounts = compliant_mounts(x, mass, q)
        x, mass = mounts["x"], mounts["mass"]
    nj = len(joints)
    zeta = damping_ratios(spec.damping, sh.rod_material, sh.string_material)
    damping = member_damping(stiffness, mass, members, is_string, zeta["strings"], zeta["rods"])
    i_joint = clamped_second_moment(spec, x, chains, joints, i_rod)
    xi, c_j = joint_bending(
        x, mass, joints, sh.rod_material.youngs_modulus_Pa, i_joint,
        zeta=zeta["joints"], rule=rule,
    )  # fmt: skip
    ratios = damping_info(
        spec.damping, zeta, stiffness, mass, members, is_string, damping, x, joints, xi, c_j
    )
    columns = _append_mounts(
        mounts,
        members=members,
        is_string=is_string,
        rest_length=rest,
        stiffness=stiffness,
        damping=damping,
        area=area,
        youngs_modulus=youngs,
        second_moment=np.r_[np.zeros(n_s), np.full(n_r, i_rod)],
        outer_radius=np.r_[np.full(n_s, r_s), np.full(n_r, r_o)],
        rod_id=np.r_[np.full(n_s, -1), np.array(rod_ids)],
        member_names=names,
        prestress_tension=tension,
    )
    return Network(
        name=spec.name,
        kind="tensegrity",
        x0_body=x,
        mass=mass,
        **columns,
        joints=joints,
        joint_rest_angle=np.full(nj, math.pi),
        joint_stiffness=xi * factor,
        joint_damping=c_j * factor,
        joint_radius=np.full(nj, r_o),
        joint_second_moment=i_joint,
        joint_names=tuple(f"joint_{b}_{m}_{e}" for b, m, e in joints),
        prop_nodes=np.array(QUAD_NODES),
        prop_radius_m=q.prop_radius_m,
        prop_handedness=np.array(q.prop_handedness),
        face_nodes=geometry.faces(),
        rod_material=sh.rod_material,
        string_material=sh.string_material,
        safety=spec.safety,
        bending_stiffness_factor=float(factor),
        joint_damping_law=spec.bending.joint_damping_law,
        string_damping_law=spec.damping.string_law,
        string_law=sh.string_material.law if sh.string_law == "catalog" else None,
        mounts=None if mounts is None else mounts["mounts"],
        sizing=sh.sizing,
        rod_length_m=shell.length,
        rod_segments=segments,
        bending_rule=rule,
        damping_ratios=ratios,
        spec=spec,
        info={
            **shell.record,
            **shares,
            "shell_mass_kg": sh.mass_kg,
            "quadcopter_mass_kg": q.mass_kg,
            "rod_string_force_ratio": force_ratio,
        },
    )


def _append_mounts(mounts: dict | None, **columns) -> dict:
    """The member columns (the :class:`Network` fields indexed by member) with the compliant
    mounts' members after the strings and rod pieces, marked by ``is_mount`` (None: no mounts).
    A mount is no rod or string: no area, modulus, section, rod or pre-tension."""
    if mounts is None:
        return {**columns, "is_mount": None}
    n, k = len(columns["members"]), len(mounts["members"])
    own = {
        "is_string": np.zeros(k, bool),
        "rest_length": mounts["rest_length"],
        "stiffness": mounts["stiffness"],
        "damping": mounts["damping"],
        "rod_id": np.full(k, -1),
    }
    out = {
        key: np.r_[col, own.get(key, np.zeros(k))]
        for key, col in columns.items()
        if key not in ("members", "member_names")
    }
    out["members"] = np.vstack([columns["members"], mounts["members"]])
    names = tuple(f"mount_{i}_{j}" for i, j in mounts["members"])
    out["member_names"] = columns["member_names"] + names
    out["is_mount"] = np.r_[np.zeros(n, bool), np.ones(k, bool)]
    return out


def compliant_mounts(x: np.ndarray, mass: np.ndarray, q) -> dict:
    """The quadcopter's mounted part on spring-dampers (``quadcopter.mount_stiffness_N_per_m``,
    docs/validation.md, candidate i).

    ``q.mounted_mass_kg`` leaves the four quadcopter nodes (a quarter from each; the rest, e.g.
    the motors, stays rigidly on the rod) and sits on four new nodes, one per quadcopter node,
    ``q.mount_offset_m`` (default 0.01 m) along body -z. Each hangs on three spring-dampers of
    stiffness ``q.mount_stiffness_N_per_m``: to its quadcopter node, to the other quadcopter node
    on the same rod and to the facing one on the other quadcopter rod (12-13-14, 13-12-15,
    14-15-12, 15-14-13), three anchors off one line, so the mass is held in every direction. Each
    damper is ``q.mount_damping_ratio`` (default 0.05) x its true critical damping 2 sqrt(k mu).
    The mounts carry no pre-tension and are no rod or string: no design check reads them.

    Returns:
        {"x": (N+4, 3), "mass": (N+4,), "members": (12, 2), "rest_length", "stiffness",
        "damping": (12,), "mounts": :class:`Mounts`}.
    """
    quad = np.array(QUAD_NODES)
    offset = DEFAULT_MOUNT_OFFSET_M if q.mount_offset_m is None else q.mount_offset_m
    zeta = DEFAULT_MOUNT_DAMPING_RATIO if q.mount_damping_ratio is None else q.mount_damping_ratio
    per_node = q.mounted_mass_kg / 4.0
    if np.any(mass[quad] - per_node <= 0):
        raise SpecError(
            f"quadcopter.mounted_mass_kg = {q.mounted_mass_kg:g} kg leaves no mass on the rod "
            f"nodes; allowed (0, {4.0 * float(mass[quad].min()):g}) kg"
        )
    mass = np.r_[mass, np.full(4, per_node)]
    mass[quad] -= per_node
    new = len(x) + np.arange(4)
    x = np.vstack([x, x[quad] - np.array([0.0, 0.0, offset])])
    partner = {12: 13, 13: 12, 14: 15, 15: 14}
    facing = {12: 14, 13: 15, 14: 12, 15: 13}
    members = np.array(
        [(int(a), int(n)) for a, n in zip(quad, new) for a in (a, partner[a], facing[a])]
    )
    rest = np.linalg.norm(x[members[:, 1]] - x[members[:, 0]], axis=1)
    stiffness = np.full(len(members), q.mount_stiffness_N_per_m)
    damping = zeta * member_critical_damping(stiffness, mass, members)
    return {
        "x": x,
        "mass": mass,
        "members": members,
        "rest_length": rest,
        "stiffness": stiffness,
        "damping": damping,
        "mounts": Mounts(
            stiffness_N_per_m=q.mount_stiffness_N_per_m,
            mounted_mass_kg=q.mounted_mass_kg,
            offset_m=offset,
            damping_ratio=zeta,
            nodes=tuple(int(n) for n in new),
        ),
    }


# --------------------------------------------------------------------------------------------
# Prop-guard builder
# --------------------------------------------------------------------------------------------


def _prop_guard_joints(arms: list, centre_straight_joints: bool) -> tuple[np.ndarray, list]:
    """The prop guard's joints and rest angles: along-arm joints at every interior arm node (the
    motors; as beams, every node), then the centre: with ``centre_straight_joints`` one straight
    joint per rod, and four cross joints (rest pi / 2) between neighbouring arms."""
    joints = [tuple(j) for j in chain_joints(arms)]
    rest_angle = [math.pi] * len(joints)
    inner = [a[1] for a in arms]
    if centre_straight_joints:
        joints += [(inner[0], 0, inner[2]), (inner[1], 0, inner[3])]
        rest_angle += [math.pi] * 2
    joints += [(inner[k], 0, inner[(k + 1) % 4]) for k in range(4)]
    rest_angle += [math.pi / 2] * 4
    return np.array(joints), rest_angle


def _build_prop_guard(spec: VehicleSpec) -> Network:
    """The paper's comparison vehicle: a flat "+" prop-guard frame (Table I; docs/conventions.md,
    "Node numbering").

    Nine nodes in the body frame's z = 0 plane: centre (0), motor nodes 1..4 at prop radius x sqrt 2
    along +x, +y, -x, -y, guard tips 5..8 one prop radius further out. Eight rod pieces; the frame
    is two solid rods (tip to tip) sharing the structure mass ``spec.shell.mass_kg``. Masses:
    m_s/5 at the centre and tips, m_q/4 at the motors. Bending joints at the motors (rest angle
    pi, i.e. straight), four cross joints at the centre (rest pi/2) and, with
    ``bending.prop_guard_joints = 10`` (default), one straight joint per rod at the centre: each
    solid rod is continuous through the centre and resists bending there (the four cross joints
    alone give no out-of-plane stiffness at the centre); 8 gives the layout of the paper's
    released code. The joints' stiffness and damping times ``bending.prop_guard_bending_factor``.
    """
    sh, q, bending = spec.shell, spec.quadcopter, spec.bending
    factor = bending.prop_guard_bending_factor
    r_p = q.prop_radius_m
    arm_motor = r_p * math.sqrt(2.0)
    arm_tip = arm_motor + r_p
    dirs = np.array([(1, 0, 0), (0, 1, 0), (-1, 0, 0), (0, -1, 0)], float)
    x0 = np.vstack([np.zeros(3), arm_motor * dirs, arm_tip * dirs])
    rod_len = 2.0 * arm_tip
    rod_mass = sh.mass_kg / 2.0
    area = rod_mass / (sh.rod_material.density_kg_m3 * rod_len)
    r_o = math.sqrt(area / math.pi)
    i_rod = tube_second_moment(r_o)
    # Four arms from the centre out (centre, motor, tip); arms k and k + 2 form solid rod k % 2.
    arms = [[0, 1, 5], [0, 2, 6], [0, 3, 7], [0, 4, 8]]
    segments = sh.prop_guard_rod_segments
    rule = "paper" if segments is None else "voronoi"
    if segments is not None:
        x0, arms = subdivide_chains(x0, arms, segments, [rod_len] * 4)
    members = np.array([(a[i], a[i + 1]) for a in arms for i in range(len(a) - 1)])
    rod_id = np.array([k % 2 for k, a in enumerate(arms) for _ in range(len(a) - 1)])
    n_m = len(members)
    rest = np.linalg.norm(x0[members[:, 1]] - x0[members[:, 0]], axis=1)
    e_r = sh.rod_material.youngs_modulus_Pa
    stiffness = e_r * area / rest
    if segments is None:
        mass = np.r_[sh.mass_kg / 5.0, np.full(4, q.mass_kg / 4.0), np.full(4, sh.mass_kg / 5.0)]
    else:  # the frame's mass spread along its rods (each arm half a rod), the motors on top
        mass = chain_masses(x0, arms, [sh.mass_kg / 4.0] * 4)
        mass[1:5] += q.mass_kg / 4.0
    no_strings = np.zeros(n_m, bool)
    zeta = damping_ratios(spec.damping, sh.rod_material)
    damping = member_damping(stiffness, mass, members, no_strings, None, zeta["rods"])
    joints, rest_angle = _prop_guard_joints(arms, bending.centre_straight_joints)
    nj = len(joints)
    xi, c_j = joint_bending(
        x0, mass, joints, e_r, np.full(nj, i_rod), zeta=zeta["joints"], shared_node=0, rule=rule
    )
    return Network(
        name=f"{spec.name}_prop_guard",
        kind="prop_guard",
        x0_body=x0,
        mass=mass,
        members=members,
        is_string=no_strings,
        rest_length=rest,
        stiffness=stiffness,
        damping=damping,
        area=np.full(n_m, area),
        youngs_modulus=np.full(n_m, e_r),
        second_moment=np.full(n_m, i_rod),
        outer_radius=np.full(n_m, r_o),
        rod_id=rod_id,
        member_names=tuple(f"arm{k}_{i}_{j}" for k, (i, j) in zip(rod_id, members)),
        prestress_tension=np.zeros(n_m),
        joints=joints,
        joint_rest_angle=np.array(rest_angle),
        joint_stiffness=xi * factor,
        joint_damping=c_j * factor,
        joint_radius=np.full(nj, r_o),
        joint_second_moment=np.full(nj, i_rod),
        joint_names=tuple(f"joint_{b}_{m}_{e}" for b, m, e in joints),
        prop_nodes=np.array([1, 2, 3, 4]),
        prop_radius_m=r_p,
        prop_handedness=np.array(q.prop_handedness),
        face_nodes=None,
        rod_material=sh.rod_material,
        string_material=None,
        safety=spec.safety,
        bending_stiffness_factor=float(factor),
        joint_damping_law=spec.bending.joint_damping_law,
        sizing="prop_guard",
        rod_length_m=rod_len,
        rod_segments=segments,
        bending_rule=rule,
        centre_straight_joints=bending.centre_straight_joints,
        damping_ratios=damping_info(
            spec.damping, zeta, stiffness, mass, members, no_strings, damping, x0, joints, xi, c_j
        ),
        spec=spec,
    )


VEHICLES = ("tensegrity", "prop_guard")
"""The vehicles a spec builds (:func:`build_network`)."""


def build_network(spec: VehicleSpec, vehicle: str = "tensegrity") -> Network:
    """Build the named vehicle ("tensegrity" or "prop_guard") from a spec: the only builder, and
    it reads nothing but the spec.

    Every knob is a spec field (``VehicleSpec.with_*`` changes one): the sizing, rods as beams
    (``shell.rod_segments``, ``shell.prop_guard_rod_segments``), the damping, the compliant
    mounts and the bending factors and prop-guard joint layout of ``[bending]``. The factors are
    scoped like the behaviour they emulate (docs/conventions.md, "Bending-stiffness factor"): the
    paper's released collision code adds the tensegrity's joint forces once per node, i.e. 16
    times, and has no such loop for the prop guard; so ``bending.bending_stiffness_factor``
    multiplies the tensegrity's joint stiffness and damping only, and the prop guard takes its
    own ``bending.prop_guard_bending_factor`` (default 1, as in the released code). Both are
    recorded (``Network.bending_factors``), so every report says which were asked for.
    """
    if vehicle == "tensegrity":
        return _build_tensegrity(spec)
    if vehicle == "prop_guard":
        return _build_prop_guard(spec)
    raise ValueError(f"unknown vehicle {vehicle!r}; allowed: tensegrity, prop_guard")
