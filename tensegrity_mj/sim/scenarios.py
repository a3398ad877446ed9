"""Wall and drop collisions in MuJoCo, with the node model's call shape and trajectory type.

``simulate(net, scenario)`` builds (and caches) the flexible model of the design with the
scenario's obstacle (wall: plane x = 0; drop: ground z = 0), places it in the scenario's initial
state (the pre-tensioned equilibrium shape in the scenario attitude, every node at the impact
velocity, the first node just touching), and steps it with ``mujoco.rollout`` in chunks until the
node model's terminal conditions: rebound (centre of mass leaving the obstacle at
``scenario.rebound_speed_mps``), separation (no node in contact once the centre of mass moves
away) or the duration. On the calling thread (``simulate``) a chunk may be run in several
calls that hand the solver's warm start on, so the last one ends at the stop; a threaded batch
runs whole chunks; both give the same rows to the bit (docs/mujoco_backend.md, "Where a case's
CPU goes"). Node positions and velocities come from framepos/framelinvel sensors at the node
sites, contact forces from MuJoCo contact sensors; member forces and bending moments are
computed from the node states by the shared force code (``forces.member_forces``, as
``Trajectory.from_states`` does), so both backends are analysed by the same stress code.

Geometry note: MuJoCo contact happens at node spheres of the rod radius r, so node centres sit
r off the obstacle surface where the node model's point nodes sit on it. The trajectory reports
MuJoCo's true node positions (shifted by r along the obstacle normal from the node model's);
member forces, stresses and clearances do not depend on the shift.

An unstable run (a MuJoCo warning, NaN, or energy growing above its initial value: the modified
energy semi-implicit Euler conserves, and above the step rule also the plain total energy) raises
:class:`SimulationError` saying what happened and what to change.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np
from numba import njit

from .. import jitcache  # noqa: F401 (the kernels' cache stamp, before any cached kernel)
from ..errors import SimulationError
from ..forces import LawTension, joint_moments, node_forces, potential_energy
from ..mjcf import GeneratedModel, generate
from ..mjcf.generator import law_actuator_name
from ..mjcf.timestep import timestep_for as _timestep_rule
from ..network import Network
from ..scenario import GRAVITY_MPS2, HalfSpace, Scenario
from ..trajectory import Trajectory
from .log import route_mujoco_warnings

route_mujoco_warnings()  # no MUJOCO_LOG.TXT in the user's folder (mujoco_log.py)

ENERGY_GROWTH_TOLERANCE = 0.02
"""Allowed rise of the total mechanical energy above its initial value (fraction): the model
dissipates (damping) or conserves (damping off) energy, so more means the step is too large."""

CHUNK_S = 5e-4
"""Simulated time per rollout call between terminal-condition checks (s)."""

_CACHE: "OrderedDict[tuple, GeneratedModel]" = OrderedDict()
_CACHE_SIZE = 8


@dataclass(frozen=True)
class _Setup:
    gm: GeneratedModel
    obstacle: str
    normal: np.ndarray
    node_radius: np.ndarray
    pos_adr: np.ndarray  # (N, 3) sensordata indices of node positions
    vel_adr: np.ndarray  # (N, 3) of node velocities
    con_found: np.ndarray  # (N,) sensordata index of "found" per node contact sensor
    con_force: np.ndarray  # (N, 3) of the contact force
    ball: (
        np.ndarray
    )  # (B,) the design joints that are MuJoCo ball joints (all but the prop guard's centre)
    ball_quat: np.ndarray  # (B, 4) of each bending ball joint's quaternion
    ball_vel: np.ndarray  # (B, 3) of its angular velocity (child frame)
    ball_axis: np.ndarray  # (B, 3) the child piece's axis in the child frame
    nstate: int


def clear_model_cache() -> None:
    """Forget the compiled models (a study that edits ``gm.model`` in place starts afresh)."""
    _CACHE.clear()
    _SETUPS.clear()
    _WORKSPACES.clear()


_RULE_STEPS: "OrderedDict[tuple, tuple]" = OrderedDict()


def timestep_for(net: Network, obstacle_stiffness_N_per_m: float) -> float:
    """:func:`tensegrity_mj.mjcf.timestep.timestep_for` (the step rule), cached per network and
    obstacle stiffness: every case asks for it three times (the model, the energy check, the
    warning), and it costs about 0.7 ms a call."""
    key = (id(net), float(obstacle_stiffness_N_per_m))
    hit = _RULE_STEPS.get(key)
    if hit is not None and hit[0] is net:
        return hit[1]
    dt = _timestep_rule(net, obstacle_stiffness_N_per_m)
    _RULE_STEPS[key] = (net, dt)
    while len(_RULE_STEPS) > _CACHE_SIZE:
        _RULE_STEPS.popitem(last=False)
    return dt


def model_for(
    net: Network,
    scenario: Scenario,
    timestep: float | None = None,
    *,
    rod_contact: bool = False,
    contact_damping_ratio: float = 0.0,
) -> GeneratedModel:
    """The (cached) flexible model of ``net`` for a scenario's obstacle, gravity and stiffness."""
    dt = (
        timestep_for(net, scenario.obstacle_stiffness_N_per_m)
        if timestep is None
        else float(timestep)
    )
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(
            f"timestep = {timestep!r} s is out of range; allowed (0, inf) s (default: "
            "timestep_for(net, k_o))"
        )
    scene = "wall" if scenario.kind == "wall" else "ground"
    friction = 0.0 if scenario.kind == "wall" else float(scenario.friction)
    key = (
        id(net),
        scene,
        bool(scenario.gravity),
        dt,
        float(scenario.obstacle_stiffness_N_per_m),
        friction,
        bool(rod_contact),
        float(contact_damping_ratio),
    )
    gm = _CACHE.get(key)
    if gm is not None and gm.network is net:
        _CACHE.move_to_end(key)
        return gm
    gm = generate(
        net,
        "flexible",
        scene,
        timestep=dt,
        gravity=scenario.gravity,
        rod_contact=rod_contact,
        obstacle_stiffness_N_per_m=scenario.obstacle_stiffness_N_per_m,
        friction=friction,
        contact_damping_ratio=contact_damping_ratio,
        node_sensors=True,
    )
    _add_contact_sensors(gm, scene)
    _CACHE[key] = gm
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return gm


IMU_SENSORS = ("imu_gyro", "imu_accelerometer", "imu_quat", "imu_pos", "imu_linvel")
"""The generator's IMU, which a collision run does not read. It is taken out of the collision
model: its accelerometer is an acceleration-stage sensor, for which MuJoCo runs
``mj_rnePostConstraint`` (the bodies' accelerations and interaction forces) every step; without
the IMU a step of the reference wall case takes 8.6 us instead of 9.7 us (docs/mujoco_backend.md,
"Where a case's CPU goes"). Sensors only read the state, so the motion is the same to the bit
without them (``scripts/bit_identity.py``: the wall case's trajectory and the MuJoCo study's
records are unchanged)."""


def _drop_propeller_actuators(gm: GeneratedModel) -> None:
    """Take the propellers' thrust and reverse-drag actuators out of the collision model's spec.

    The collision runs with the motors off, as the node model does (no thrust in Sec. II-A): the
    controls stay zero and these actuators (fixed gain, no bias, no activation) apply no force.
    They still cost: each is a site transmission, whose Jacobian and moment arm MuJoCo computes
    every step in ``mj_transmission``; without the eight of a quadcopter a step of the reference
    wall case takes 8 % less CPU, the drop's 9 %, the prop guard's 11 % (docs/mujoco_backend.md,
    "Where a case's CPU goes"). Adding their zero forces changes no value, so the sensor rows are
    the same to the bit without them (``tests/test_sim_serial.py``,
    ``scripts/bit_identity.py``). A string law's tendon actuators stay: the law drives them."""
    index = {i: name for name, i in gm.actuators.items()}
    for i in (*gm.prop_actuator, *gm.prop_reverse_actuator):
        gm.spec.delete(gm.spec.actuator(index[int(i)]))


def _add_contact_sensors(gm: GeneratedModel, obstacle: str) -> None:
    """Per node, a contact sensor giving the net contact force with the obstacle (world frame);
    per bending joint, ball quaternion and angular velocity sensors (the moment MuJoCo applies).
    The IMU's sensors go (:data:`IMU_SENSORS`), and so do the propellers' actuators
    (:func:`_drop_propeller_actuators`: ``gm.prop_actuator`` and ``gm.prop_reverse_actuator``
    are then empty, ``gm.actuators`` the ones left)."""
    s = gm.spec
    for name in IMU_SENSORS:
        s.delete(s.sensor(name))
    _drop_propeller_actuators(gm)
    for q in np.flatnonzero(gm.bend_joint >= 0):
        name = gm.network.joint_names[q]
        s.add_sensor(
            name=f"{name}_quat",
            type=mujoco.mjtSensor.mjSENS_BALLQUAT,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            objname=name,
        )
        s.add_sensor(
            name=f"{name}_angvel",
            type=mujoco.mjtSensor.mjSENS_BALLANGVEL,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            objname=name,
        )
    for i in range(gm.network.n_nodes):
        name = f"node{i}_contact"
        sen = s.add_sensor(
            name=name,
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_GEOM,
            objname=f"node{i}",
            reftype=mujoco.mjtObj.mjOBJ_GEOM,
            refname=obstacle,
        )
        sen.intprm[0] = 1 | 2  # data = found | force
        sen.intprm[1] = 3  # reduce = netforce (global frame)
        sen.intprm[2] = 1  # num = 1
    model = s.compile()
    gm.model = model
    gm.actuators = {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i): i for i in range(model.nu)
    }
    gm.prop_actuator = gm.prop_reverse_actuator = np.zeros(0, int)
    for i in range(model.nsensor):
        n = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, i)
        gm.sensors[n] = i
        gm.sensor_adr[n] = slice(
            int(model.sensor_adr[i]), int(model.sensor_adr[i] + model.sensor_dim[i])
        )


_SETUPS: "OrderedDict[tuple, tuple]" = OrderedDict()


def _setup(gm: GeneratedModel, scenario: Scenario) -> _Setup:
    """:func:`_make_setup`, cached per model and obstacle (it depends on nothing else; the node
    radii are compared each time, so an edit of ``gm.model``'s geoms is seen)."""
    key = (id(gm), scenario.kind == "wall", tuple(float(c) for c in scenario.normal))
    hit = _SETUPS.get(key)
    if (
        hit is not None
        and hit[0] is gm
        and hit[1] is gm.model
        and np.array_equal(hit[2].node_radius, gm.model.geom_size[gm.node_geom, 0])
    ):
        return hit[2]
    st = _make_setup(gm, scenario)
    _SETUPS[key] = (gm, gm.model, st)
    while len(_SETUPS) > _CACHE_SIZE:
        _SETUPS.popitem(last=False)
    return st


def _make_setup(gm: GeneratedModel, scenario: Scenario) -> _Setup:
    net = gm.network
    n = net.n_nodes
    adr = gm.sensor_adr
    pos = np.array(
        [np.arange(adr[f"node{i}_pos"].start, adr[f"node{i}_pos"].stop) for i in range(n)]
    )
    vel = np.array(
        [np.arange(adr[f"node{i}_vel"].start, adr[f"node{i}_vel"].stop) for i in range(n)]
    )
    found = np.array([adr[f"node{i}_contact"].start for i in range(n)])
    force = np.array(
        [
            np.arange(adr[f"node{i}_contact"].start + 1, adr[f"node{i}_contact"].start + 4)
            for i in range(n)
        ]
    )
    radius = gm.model.geom_size[gm.node_geom, 0].copy()
    nstate = mujoco.mj_stateSize(gm.model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    ball = np.flatnonzero(gm.bend_joint >= 0)
    names = [net.joint_names[q] for q in ball]
    bq = np.array(
        [np.arange(adr[f"{q}_quat"].start, adr[f"{q}_quat"].stop) for q in names], int
    ).reshape(-1, 4)
    bv = np.array(
        [np.arange(adr[f"{q}_angvel"].start, adr[f"{q}_angvel"].stop) for q in names], int
    ).reshape(-1, 3)
    axes = []
    for q in ball:
        b, m, e = net.joints[q]
        child = b if gm.node_body[b] == gm.model.jnt_bodyid[gm.bend_joint[q]] else e
        a = net.x0_body[child] - net.x0_body[m]  # body frames keep the design orientation
        axes.append(a / np.linalg.norm(a))
    return _Setup(
        gm,
        "wall" if scenario.kind == "wall" else "ground",
        scenario.normal,
        radius,
        pos,
        vel,
        found,
        force,
        ball,
        bq,
        bv,
        np.array(axes).reshape(-1, 3),
        nstate,
    )


_JOINT_NETS: "OrderedDict[tuple, tuple]" = OrderedDict()


def _joints_only(net: Network, joints: np.ndarray) -> Network:
    """``net`` keeping only the joints ``joints`` (cached): the force code's joint kernel works
    joint by joint (each piece vector is x_j - x_i exactly, whatever rows the gather holds), so
    their moments are bit for bit those of the whole network, at the cost of these joints only
    (the prop guard's six centre joints of ten: a quarter of its case's Python time)."""
    key = (id(net), tuple(int(q) for q in joints))
    hit = _JOINT_NETS.get(key)
    if hit is not None and hit[0] is net:
        return hit[1]
    q = np.asarray(joints, int)
    sub = dataclasses.replace(
        net,
        joints=net.joints[q],
        joint_rest_angle=net.joint_rest_angle[q],
        joint_stiffness=net.joint_stiffness[q],
        joint_damping=net.joint_damping[q],
        joint_radius=net.joint_radius[q],
        joint_second_moment=net.joint_second_moment[q],
        joint_names=tuple(net.joint_names[k] for k in q),
    )
    _JOINT_NETS[key] = (net, sub)
    while len(_JOINT_NETS) > _CACHE_SIZE:
        _JOINT_NETS.popitem(last=False)
    return sub


def ball_joint_moments(
    net: Network,
    quat: np.ndarray,
    angvel: np.ndarray,
    axis: np.ndarray,
    joints: np.ndarray | None = None,
) -> np.ndarray:
    """Bending moment (T, B) N m that MuJoCo's ball joints apply: |xi r + c omega| without its
    component along the child piece (twist), r the rotation vector of the joint quaternion.
    ``joints``: the design joints (B,) the columns belong to (default: all)."""
    q = np.arange(len(net.joints)) if joints is None else np.asarray(joints, int)
    w = np.abs(quat[..., 0])
    v = quat[..., 1:] * np.sign(np.where(quat[..., :1] == 0, 1.0, quat[..., :1]))
    sv = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(sv, w)
    rotvec = v * np.where(sv > 1e-300, angle / np.where(sv > 1e-300, sv, 1.0), 2.0)[..., None]
    m = net.joint_stiffness[q, None] * rotvec + net.joint_damping[q, None] * angvel
    m = m - (m * axis).sum(axis=-1, keepdims=True) * axis
    return np.linalg.norm(m, axis=-1)


@njit(cache=True)
def _ball_rotation_parts(rows, quat_adr):  # pragma: no cover - compiled
    """Stage one of :func:`_ball_moments_from_rows`: per sample and ball joint, |w| and the
    vector part v (sign-turned to w >= 0) of the joint quaternion read from the sensor rows, and
    |v|, in :func:`ball_joint_moments`' operations and order (a norm of 3 terms sums left to right
    in numpy too)."""
    n_t, n_b = rows.shape[0], quat_adr.shape[0]
    w, sv, v = np.empty((n_t, n_b)), np.empty((n_t, n_b)), np.empty((n_t, n_b, 3))
    for t in range(n_t):
        for b in range(n_b):
            q0 = rows[t, quat_adr[b, 0]]
            sign = np.sign(1.0 if q0 == 0 else q0)
            v0 = rows[t, quat_adr[b, 1]] * sign
            v1 = rows[t, quat_adr[b, 2]] * sign
            v2 = rows[t, quat_adr[b, 3]] * sign
            w[t, b] = abs(q0)
            sv[t, b] = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            v[t, b, 0], v[t, b, 1], v[t, b, 2] = v0, v1, v2
    return w, sv, v


@njit(cache=True)
def _ball_moment_kernel(rows, vel_adr, v, sv, angle, stiffness, damping, axis):  # pragma: no cover
    """Stage two: |xi r + c omega| without its component along the child piece, r = v angle/|v|
    (2 v where |v| vanishes), as :func:`ball_joint_moments` computes it."""
    n_t, n_b = v.shape[0], v.shape[1]
    out = np.empty((n_t, n_b))
    for t in range(n_t):
        for b in range(n_b):
            s = sv[t, b]
            f = angle[t, b] / s if s > 1e-300 else 2.0
            m0 = stiffness[b] * (v[t, b, 0] * f) + damping[b] * rows[t, vel_adr[b, 0]]
            m1 = stiffness[b] * (v[t, b, 1] * f) + damping[b] * rows[t, vel_adr[b, 1]]
            m2 = stiffness[b] * (v[t, b, 2] * f) + damping[b] * rows[t, vel_adr[b, 2]]
            along = m0 * axis[b, 0] + m1 * axis[b, 1] + m2 * axis[b, 2]
            m0, m1, m2 = m0 - along * axis[b, 0], m1 - along * axis[b, 1], m2 - along * axis[b, 2]
            out[t, b] = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
    return out


def _ball_moments_from_rows(net: Network, st: "_Setup", rows: np.ndarray) -> np.ndarray:
    """:func:`ball_joint_moments` of the setup's ball joints straight from the sensor rows
    (T, B), bit for bit: compiled but for the arctangent, which stays numpy's (its SIMD
    arctan2 and libm's atan2 may differ in the last bit)."""
    rows = np.ascontiguousarray(rows)
    w, sv, v = _ball_rotation_parts(rows, st.ball_quat)
    angle = 2.0 * np.arctan2(sv, w)
    q = np.asarray(st.ball, int)
    return _ball_moment_kernel(
        rows,
        st.ball_vel,
        v,
        sv,
        angle,
        np.ascontiguousarray(net.joint_stiffness[q], float),
        np.ascontiguousarray(net.joint_damping[q], float),
        np.ascontiguousarray(st.ball_axis, float),
    )


def place(gm: GeneratedModel, scenario: Scenario) -> tuple[mujoco.MjModel, np.ndarray]:
    """The model and full physics state for ``scenario.initial_state(net)``: the pre-tensioned
    design shape in the scenario attitude, every body at the impact velocity, node spheres just
    touching the obstacle.

    Free-joint roots (plain rods) are placed through ``qpos``; the spin-free roots of the
    quadcopter chains (slides and swing hinges, see the generator) through a copy of the model
    whose root ``body_pos``/``body_quat`` carry the attitude, so their joints start at zero.
    """
    model = copy.copy(gm.model)
    data = mujoco.MjData(model)
    state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    _place_into(gm, scenario, model, data, state)
    return model, state


def _place_into(
    gm: GeneratedModel,
    scenario: Scenario,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    state: np.ndarray,
    roots: list | None = None,
) -> None:
    """:func:`place` into a given model (``gm.model`` or a copy of it: its gimbal roots'
    ``body_pos``/``body_quat`` are overwritten) and a data of it (reset here), the state written
    to ``state``; ``roots``: :func:`_roots` of ``gm``, if known."""
    net = gm.network
    x, v = scenario.initial_state(net)
    rot = np.asarray(scenario.attitude, float)
    shift = x[0] - rot @ net.x0_body[0]
    if not np.allclose(x - net.x0_body @ rot.T, shift, atol=1e-9):
        raise ValueError(
            "scenario.initial_state is not a rigid placement of the design shape; "
            "the MuJoCo backend starts from the equilibrium shape"
        )
    if not np.allclose(v, v[0], atol=1e-12):
        raise ValueError(
            "scenario.initial_state velocities differ between nodes; the MuJoCo backend needs a "
            "uniform initial velocity"
        )
    radius = float(model.geom_size[gm.node_geom, 0].max())
    shift = shift + radius * scenario.normal
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.ravel())
    mujoco.mj_resetData(model, data)  # a fresh MjData's state: qpos0, zero velocities, time 0
    for i, bid, gimbal in _roots(gm) if roots is None else roots:
        if gimbal:
            model.body_pos[bid] = rot @ net.x0_body[i] + shift
            model.body_quat[bid] = quat
            for k in range(3):  # slides along the root's own (rotated) axes
                j = model.body_jntadr[bid] + k
                data.qvel[model.jnt_dofadr[j]] = v[0] @ rot[:, k]
        else:
            j = model.body_jntadr[bid]
            qa, va = model.jnt_qposadr[j], model.jnt_dofadr[j]
            data.qpos[qa : qa + 3] = rot @ net.x0_body[i] + shift
            data.qpos[qa + 3 : qa + 7] = quat
            data.qvel[va : va + 3] = v[0]
            data.qvel[va + 3 : va + 6] = 0.0
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)


def _roots(gm: GeneratedModel) -> list[tuple[int, int, bool]]:
    """(node, body, is a gimbal root) of every node whose body hangs on the world: the bodies
    :func:`place` positions."""
    model = gm.model
    gimbal = set(gm.info.get("gimbal_roots", ()))
    return [
        (i, int(bid), model.body(bid).name in gimbal)
        for i, bid in enumerate(gm.node_body)
        if model.body_parentid[bid] == 0
    ]


@njit(cache=True)
def _energy_parts(x, v, mass, ends, stiffness, rest, slack, joints, xi, rest_angle, normal,
                  offset, k_o, gravity, g):  # fmt: skip  # pragma: no cover - compiled
    """(kinetic, potential) energy (T,) of node states: :func:`forces.potential_energy`'s terms
    (members, slack strings storing none, bending joints, one penalty half-space, gravity above
    the first sample's heights) in one pass, summed in sample order (round-off apart from the
    numpy form; the energy only gates the stability check)."""
    n_t, n_n = x.shape[0], x.shape[1]
    ke, pe = np.empty(n_t), np.empty(n_t)
    for t in range(n_t):
        kin = 0.0
        for n in range(n_n):
            kin += mass[n] * (v[t, n, 0] ** 2 + v[t, n, 1] ** 2 + v[t, n, 2] ** 2)
        ke[t] = 0.5 * kin
        springs = 0.0
        for m in range(ends.shape[0]):
            i, j = ends[m, 0], ends[m, 1]
            d0, d1, d2 = x[t, j, 0] - x[t, i, 0], x[t, j, 1] - x[t, i, 1], x[t, j, 2] - x[t, i, 2]
            stretch = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - rest[m]
            if slack[m] and stretch < 0.0:
                stretch = 0.0
            springs += stiffness[m] * stretch * stretch
        for q in range(joints.shape[0]):
            b, m, e = joints[q, 0], joints[q, 1], joints[q, 2]
            u0, u1, u2 = x[t, b, 0] - x[t, m, 0], x[t, b, 1] - x[t, m, 1], x[t, b, 2] - x[t, m, 2]
            w0, w1, w2 = x[t, e, 0] - x[t, m, 0], x[t, e, 1] - x[t, m, 1], x[t, e, 2] - x[t, m, 2]
            c0, c1, c2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
            theta = (
                math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), u0 * w0 + u1 * w1 + u2 * w2)
                - rest_angle[q]
            )
            springs += xi[q] * theta * theta
        contact, height = 0.0, 0.0
        for n in range(n_n):
            p = offset - (x[t, n, 0] * normal[0] + x[t, n, 1] * normal[1] + x[t, n, 2] * normal[2])
            if p > 0.0:
                contact += p * p
            if gravity:
                height += mass[n] * (x[t, n, 2] - x[0, n, 2])
        pe[t] = 0.5 * springs + 0.5 * k_o * contact + g * height
    return ke, pe


def energy(
    net: Network,
    x: np.ndarray,
    v: np.ndarray,
    contact_stiffness_N_per_m: float,
    normal: np.ndarray,
    surface_offset_m: float = 0.0,
    gravity: bool = False,
    euler_step_s: float = 0.0,
    consecutive_steps: bool = False,
) -> np.ndarray:
    """Total mechanical energy (T,) J of node states: kinetic + members + bending + penalty contact
    (+ gravity, relative to the heights of the first sample, so the first value is the kinetic plus
    elastic energy). ``surface_offset_m``: node-centre height above the obstacle at first touch.

    ``euler_step_s`` = h > 0 adds (h/2) sum_i f_i . v_i (f_i the conservative force on node i:
    members and joints at zero velocity, contact, gravity): the first-order term of the modified
    energy that semi-implicit Euler conserves for states sampled before each step (exactly, for a
    linear oscillator). The plain energy oscillates by O(omega h) within every contact; when all
    nodes hit at once (the flat prop guard dropped level) that alone is a few percent of the total,
    while the modified energy stays flat unless the step is really unstable.
    ``consecutive_steps``: the samples are every physics step (x_n - x_(n-1) = h v_n), so the term
    is -(U_n - U_(n-1)) / 2 to the same order: the potential energy averaged over the two samples,
    without evaluating forces (the force route costs about as much as the MuJoCo run itself)."""
    obstacle = HalfSpace(
        tuple(np.asarray(normal, float)), surface_offset_m, contact_stiffness_N_per_m
    )
    if net.string_law is None and (euler_step_s <= 0 or consecutive_steps):  # compiled
        nj = len(net.joints)
        ke, pe = _energy_parts(
            np.ascontiguousarray(x, float),
            np.ascontiguousarray(v, float),
            np.asarray(net.mass, float),
            net.members,
            np.broadcast_to(np.asarray(net.stiffness, float), (net.n_members,)),
            np.asarray(net.rest_length, float),
            np.asarray(net.is_string, bool),
            np.asarray(net.joints).reshape(nj, 3),
            np.asarray(net.joint_stiffness, float).reshape(nj),
            np.asarray(net.joint_rest_angle, float).reshape(nj),
            np.asarray(normal, float),
            float(surface_offset_m),
            float(contact_stiffness_N_per_m),
            bool(gravity),
            GRAVITY_MPS2,
        )
        if euler_step_s > 0:
            pe = 0.5 * (pe + np.concatenate([pe[:1], pe[:-1]]))
        return ke + pe
    ke = 0.5 * np.einsum("n,tnk->t", net.mass, v * v)
    pe = potential_energy(net, x, (obstacle,), gravity, x[:1, :, 2])
    pen = obstacle.penetration(x)
    if euler_step_s > 0 and consecutive_steps:
        pe = 0.5 * (pe + np.concatenate([pe[:1], pe[:-1]]))
    elif euler_step_s > 0:
        f = (
            node_forces(net, x, np.zeros_like(v))
            + contact_stiffness_N_per_m * pen[..., None] * normal
        )
        if gravity:
            f[..., 2] -= GRAVITY_MPS2 * net.mass
        pe = pe + 0.5 * euler_step_s * np.einsum("tnk,tnk->t", f, v)
    return ke + pe


def simulate(
    net: Network,
    scenario: Scenario,
    timestep: float | None = None,
    *,
    record_every: int = 1,
    rod_contact: bool = False,
    contact_damping_ratio: float = 0.0,
    check_energy: bool = True,
    terminate: bool = True,
) -> Trajectory:
    """Run a wall or drop collision in MuJoCo (same call shape as ``analytic.solver.simulate``).

    Args:
        net: the design (a tensegrity or a 10-joint prop-guard network).
        scenario: ``wall_scenario(...)`` or ``drop_scenario(...)``.
        timestep: physics step (s); default ``timestep_for(net, k_o)`` (omega_max dt = 0.5, chosen
            by measurement, see :mod:`tensegrity_mj.mjcf.timestep`; 4 us for the reference case).
        record_every: keep every k-th physics step in the trajectory (1: all).
        rod_contact: rods collide along their length too (the node model: nodes only).
        contact_damping_ratio: obstacle contact damping as a fraction of critical (node model: 0).
        check_energy: raise if the total energy grows (instability).
        terminate: stop at rebound/separation as the node model does (False: run the duration).

    Returns:
        The :class:`Trajectory` (backend "mujoco"), status "rebound", "separation" or "duration".

    Raises:
        SimulationError: MuJoCo warning, NaN or energy growth, with what to change.
    """
    return simulate_batch(
        net,
        [scenario],
        timestep,
        record_every=record_every,
        rod_contact=rod_contact,
        contact_damping_ratio=contact_damping_ratio,
        check_energy=check_energy,
        terminate=terminate,
        nthread=0,
    )[0]


def simulate_batch(
    net: Network,
    scenarios,
    timestep: float | None = None,
    *,
    nthread: int | None = None,
    record_every: int = 1,
    rod_contact: bool = False,
    contact_damping_ratio: float = 0.0,
    check_energy: bool = True,
    terminate: bool = True,
) -> list[Trajectory]:
    """Many collisions of one design in parallel native threads (``mujoco.rollout``).

    Scenarios that share obstacle kind, gravity, stiffness and friction share one compiled model;
    each group runs as one batched rollout, chunk by chunk, until every member has stopped.

    Args:
        net: the design.
        scenarios: sequence of :class:`Scenario`.
        timestep: physics step (s).
        nthread: rollout threads (None: all cores; 0: the calling thread only).
        record_every, rod_contact, contact_damping_ratio, check_energy, terminate: as in
            :func:`simulate`.

    Returns:
        One trajectory per scenario, in order.
    """
    scenarios = list(scenarios)
    if not scenarios:
        return []
    if not (isinstance(record_every, int) and record_every >= 1):
        raise ValueError(f"record_every = {record_every!r} must be an integer >= 1")
    if nthread is None:
        import os

        nthread = os.cpu_count() or 1
    groups: dict = {}
    for k, sc in enumerate(scenarios):
        if not isinstance(sc, Scenario):
            raise ValueError(
                f"scenario {k} is a {type(sc).__name__}, expected tensegrity_mj.scenario.Scenario"
            )
        gm = model_for(
            net, sc, timestep, rod_contact=rod_contact, contact_damping_ratio=contact_damping_ratio
        )
        groups.setdefault(id(gm), (gm, []))[1].append(k)
    out: list = [None] * len(scenarios)
    for gm, idx in groups.values():
        trajs = _run_group(
            gm, [scenarios[k] for k in idx], nthread, record_every, check_energy, terminate
        )
        for k, tr in zip(idx, trajs):
            out[k] = tr
    return out


def _run_group(
    gm: GeneratedModel,
    scenarios: list,
    nthread: int,
    record_every: int,
    check_energy: bool,
    terminate: bool,
) -> list[Trajectory]:
    """Scenarios of one compiled model: a batched rollout, then one trajectory per scenario."""
    st = _setup(gm, scenarios[0])
    nthreads = max(1, min(nthread, len(scenarios))) if nthread else 0
    if gm.network.string_law is not None:
        runs, wall_clock = _roll_out_law(gm, st, scenarios, nthreads, record_every, terminate)
    elif nthreads == 0:
        runs, wall_clock = _roll_out_serial(gm, st, scenarios, record_every, terminate)
    else:
        runs, wall_clock = _roll_out_threads(gm, st, scenarios, nthreads, record_every, terminate)
    batch = {"batch_size": len(scenarios), "nthread": nthreads, "batch_wall_clock_s": wall_clock}
    return [
        _member_trajectory(gm, st, sc, *run, record_every, check_energy, batch)
        for sc, run in zip(scenarios, runs)
    ]


@dataclass
class _Workspace:
    """What a serial run needs besides the model: reused from case to case (an ``MjData`` costs
    0.35 ms to allocate, a model copy 0.25 ms, both more than a hundred physics steps' worth of
    Python), one user at a time (:func:`_workspace`)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    roots: list  # _roots(gm)
    state: np.ndarray  # (1, nstate) the initial state of the next rollout call
    warm: np.ndarray  # (1, nv) its warm start, the solver's accelerations of the step before
    rows: np.ndarray  # (capacity, nsensordata) the sensor rows of the run
    lock: threading.Lock


_WORKSPACES: "OrderedDict[int, tuple[GeneratedModel, _Workspace]]" = OrderedDict()

ROWS_KEPT_BYTES = 16 * 2**20
"""A workspace keeps its row buffer for the next run up to this size (16 MiB: a terminated wall
case's 2 700 rows of 188 values are 4 MiB); a longer run's (``terminate=False`` over the whole
duration) is let go, so eight cached workspaces cannot hold on to much memory."""


def _new_workspace(gm: GeneratedModel, model: mujoco.MjModel) -> _Workspace:
    nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return _Workspace(
        model,
        mujoco.MjData(model),
        _roots(gm),
        np.empty((1, nstate)),
        np.empty((1, model.nv)),
        np.empty((0, model.nsensordata)),
        threading.Lock(),
    )


@contextlib.contextmanager
def _workspace(gm: GeneratedModel):
    """A workspace on ``gm.model`` itself, whose gimbal roots' ``body_pos``/``body_quat`` the
    run overwrites (:func:`_place_into`) and which are put back afterwards, bit for bit; a model
    copy per case (what :func:`place` makes) is not needed when the cases run one after another.
    A caller's edit of ``gm.model`` (a study setting ``opt.integrator``) is seen, as with the
    copy. While another thread holds it, a private copy of the model serves instead."""
    hit = _WORKSPACES.get(id(gm))
    if hit is not None and hit[0] is gm and hit[1].model is gm.model:
        ws = hit[1]
        _WORKSPACES.move_to_end(id(gm))
    else:
        ws = _new_workspace(gm, gm.model)
        _WORKSPACES[id(gm)] = (gm, ws)
        while len(_WORKSPACES) > _CACHE_SIZE:
            _WORKSPACES.popitem(last=False)
    if not ws.lock.acquire(blocking=False):
        yield _new_workspace(gm, copy.copy(gm.model))
        return
    gimbal = [bid for _, bid, is_gimbal in ws.roots if is_gimbal]
    pos, quat = ws.model.body_pos[gimbal].copy(), ws.model.body_quat[gimbal].copy()
    try:
        yield ws
    finally:
        ws.model.body_pos[gimbal] = pos
        ws.model.body_quat[gimbal] = quat
        ws.lock.release()


STOP_MARGIN = 1e-10
"""Relative margin of :func:`_stop_screen`: a row is decided by the compiled screen only where
its centre-of-mass normal speed is further than this (relative to the sum of the terms it adds)
from the rebound speed and from zero, and every node's penetration further than this (relative
to the terms of the plane distance) from zero. Summation order moves a sum of n terms by at most
about n x 1.1e-16 of the sum of their magnitudes (48 terms: 5e-15), so outside the margin numpy's
order (:func:`_stop_in_chunk`) and the screen's give the same comparison; inside it, numpy's
test decides."""


@njit(cache=True)
def _stop_screen(rows, pos_adr, vel_adr, normal, w, surface, rebound, margin, vn_before):
    """The stop test of :func:`_stop_in_chunk` on sensor rows, compiled and without copies:
    (first row certainly at the rebound speed, first row the screen cannot decide, the last
    row's centre-of-mass normal speed, the one before it); -1 where there is none. A row cannot
    be decided where its speed is within the margin of the rebound speed, where a separation is
    possible (speed not certainly <= 0 and no node certainly in contact), or it is not finite;
    the screen stops at the first row it cannot decide or that rebounds."""
    n_n = pos_adr.shape[0]
    vn_last, vn_prev = vn_before, vn_before
    for t in range(rows.shape[0]):
        vn, scale = 0.0, 0.0
        pen_max, pen_scale = -np.inf, 0.0
        for n in range(n_n):
            v0, v1, v2 = rows[t, vel_adr[n, 0]], rows[t, vel_adr[n, 1]], rows[t, vel_adr[n, 2]]
            vn += w[n] * (v0 * normal[0] + v1 * normal[1] + v2 * normal[2])
            scale += w[n] * (abs(v0 * normal[0]) + abs(v1 * normal[1]) + abs(v2 * normal[2]))
            x0, x1, x2 = rows[t, pos_adr[n, 0]], rows[t, pos_adr[n, 1]], rows[t, pos_adr[n, 2]]
            pen = surface - (x0 * normal[0] + x1 * normal[1] + x2 * normal[2])
            if pen > pen_max:
                pen_max = pen
                pen_scale = (
                    abs(surface) + abs(x0 * normal[0]) + abs(x1 * normal[1]) + abs(x2 * normal[2])
                )
        vn_prev, vn_last = vn_last, vn
        if not (math.isfinite(vn) and math.isfinite(pen_max) and math.isfinite(scale)):
            return -1, t, vn_last, vn_prev
        tol = margin * (scale + abs(rebound))
        if vn >= rebound + tol:
            return t, -1, vn_last, vn_prev
        if vn > rebound - tol:
            return -1, t, vn_last, vn_prev
        if vn > -margin * scale and pen_max < margin * pen_scale:  # a separation is possible
            return -1, t, vn_last, vn_prev
    return -1, -1, vn_last, vn_prev


def _steps_to_rebound(vn_last: float, vn_prev: float, rebound: float, most: int) -> int:
    """How many steps the next rollout call takes within a chunk: all that is left of it, or,
    where the centre of mass speeds up towards the rebound speed, one past where the last two
    rows' slope reaches it (at least 4). Only the cost depends on it: the rows are the same
    whatever the calls' lengths (the warm start is handed on), and the stop is where the test
    finds it."""
    slope = vn_last - vn_prev
    if not (slope > 0.0 and math.isfinite(slope)):
        return most
    est = (rebound - vn_last) / slope
    if not est < most:
        return most
    return min(most, max(4, int(math.ceil(est)) + 1))


def _roll_out_threads(
    gm: GeneratedModel,
    st: _Setup,
    scenarios: list,
    nthreads: int,
    record_every: int,
    terminate: bool,
) -> tuple[list[tuple], float]:
    """A batch on ``nthreads`` threads, each running :func:`_roll_out_serial` on every
    ``nthreads``-th scenario (``mujoco.rollout`` releases the GIL while it steps): the serial
    run's rows and stops, so the same trajectories as :func:`_roll_out`'s whole chunks, without
    its steps past the stop. The first error a thread meets is raised."""
    runs: list = [None] * len(scenarios)
    errors: list = []

    def work(idx: list) -> None:
        try:
            got, _ = _roll_out_serial(gm, st, [scenarios[k] for k in idx], record_every,
                                      terminate, own_rows=True)  # fmt: skip
            for k, run in zip(idx, got):
                runs[k] = run
        except BaseException as exc:  # noqa: BLE001 - re-raised on the calling thread
            errors.append(exc)

    t0 = time.perf_counter()
    threads = [
        threading.Thread(target=work, args=(list(range(j, len(scenarios), nthreads)),))
        for j in range(nthreads)
    ]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    if errors:
        raise errors[0]
    return runs, time.perf_counter() - t0


def _roll_out_serial(
    gm: GeneratedModel,
    st: _Setup,
    scenarios: list,
    record_every: int,
    terminate: bool,
    own_rows: bool = False,
) -> tuple[list[tuple], float]:
    """:func:`_roll_out` on the calling thread, one scenario after another, with the same rows
    to the bit: the same chunks (each ``mujoco.rollout`` chunk starts from the saved state with a
    zero warm start, so the chunk boundaries are kept), a chunk run in one or more calls that hand
    the warm start on (bit-identical to one call), the rows written straight into one buffer. The
    last chunk is cut where the stop test finds the stop (:func:`_steps_to_rebound`,
    :func:`_stop_screen`): no steps past the rebound are simulated to be thrown away.
    ``own_rows``: every run's rows are its own copy (else a single run's are a view of the
    workspace's buffer, which the next run overwrites)."""
    net = gm.network
    dt = float(gm.model.opt.timestep)
    chunk = max(1, int(round(CHUNK_S / dt)))
    w = net.mass / net.mass.sum()
    surface = float(st.node_radius.max())
    runs = []
    t0 = time.perf_counter()
    with _workspace(gm) as ws, mujoco.rollout.Rollout(nthread=0) as roll:
        for sc in scenarios:
            _place_into(gm, sc, ws.model, ws.data, ws.state[0], ws.roots)
            max_steps = int(math.ceil(sc.duration_s / dt - 1e-9))
            steps, status = _serial_run(ws, roll, gm, st, sc, w, surface, max_steps, chunk,
                                        terminate)  # fmt: skip
            kept = np.arange(0, steps, record_every)
            if record_every > 1 and (steps - 1) % record_every:
                kept = np.append(kept, steps - 1)
            rows = ws.rows[:steps] if record_every == 1 else ws.rows[kept]
            if record_every == 1 and (own_rows or len(scenarios) > 1):  # the buffer is reused
                rows = rows.copy()
            runs.append(([rows], [kept * dt], status, steps))
        if ws.rows.nbytes > ROWS_KEPT_BYTES:  # a long run's buffer is not kept (a view may be)
            ws.rows = np.empty((0, ws.rows.shape[1]))
    return runs, time.perf_counter() - t0


def _serial_run(ws, roll, gm, st, sc, w, surface, max_steps, chunk, terminate):
    """One scenario's chunks into ``ws.rows``: (steps kept, status)."""
    model = ws.model
    nsens = model.nsensordata
    steps, status = 0, "duration"
    vn_last = vn_prev = math.nan
    while steps < max_steps:
        n_chunk = min(chunk, max_steps - steps)
        if len(ws.rows) < steps + n_chunk:  # grow the buffer, keeping the rows so far
            grown = np.empty((max(steps + n_chunk, 2 * len(ws.rows), 4 * chunk), nsens))
            grown[:steps] = ws.rows[:steps]
            ws.rows = grown
        done, take, warm = 0, n_chunk, None
        while done < n_chunk:
            n = n_chunk - done
            if terminate:
                n = _steps_to_rebound(vn_last, vn_prev, sc.rebound_speed_mps, n)
            _serial_call(ws, roll, gm, sc, steps, steps + done, n, warm)
            done += n
            warm = ws.warm
            if not terminate:
                continue
            rebound, unclear, vn_last, vn_prev = _stop_screen(
                ws.rows[steps + done - n : steps + done], st.pos_adr, st.vel_adr, st.normal, w,
                surface, sc.rebound_speed_mps, STOP_MARGIN, vn_last,
            )  # fmt: skip
            if rebound >= 0:
                take, status = done - n + rebound + 1, "rebound"
                break
            if unclear >= 0:  # numpy's test on the whole chunk decides, as it always did
                if done < n_chunk:
                    _serial_call(ws, roll, gm, sc, steps, steps + done, n_chunk - done, warm)
                take, status = _stop_in_chunk(
                    ws.rows[steps : steps + n_chunk], st, w, surface, sc.rebound_speed_mps, True
                )
                break
        steps += take
        if status != "duration":
            break
    return steps, status


def _serial_call(ws, roll, gm, sc, chunk_start, first, n, warm) -> None:
    """``n`` physics steps from ``ws.state`` (warm start ``warm``, None: zero) with their sensor
    rows into ``ws.rows[first:first + n]``; the state and warm start after them back into
    ``ws``."""
    model, data = ws.model, ws.data
    out = ws.rows[first : first + n].reshape(1, n, model.nsensordata)  # a view: written in place
    roll.rollout([model], [data], ws.state, nstep=n, initial_warmstart=warm, state=None,
                 sensordata=out, skip_checks=True)  # fmt: skip
    dt = float(model.opt.timestep)
    _check_warnings([data], gm, sc, dt)
    mujoco.mj_getState(model, data, ws.state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    if not np.isfinite(ws.state).all():  # NaN does not heal: the last state shows it
        raise SimulationError(
            _unstable_message("the state became NaN/inf", sc, dt, chunk_start * dt, gm.network)
        )
    ws.warm[0] = data.qacc_warmstart


def _place_batch(gm: GeneratedModel, scenarios: list) -> tuple[list, np.ndarray]:
    """:func:`place` for a batch run concurrently: a model copy per scenario only where gimbal
    roots are placed through the model (else all share ``gm.model``, which the run only reads),
    one scratch ``MjData`` for all the states."""
    roots = _roots(gm)
    gimbal = any(is_gimbal for _, _, is_gimbal in roots)
    scratch = mujoco.MjData(gm.model)
    nstate = mujoco.mj_stateSize(gm.model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    models, states = [], np.empty((len(scenarios), nstate))
    for k, sc in enumerate(scenarios):
        model = copy.copy(gm.model) if gimbal else gm.model
        _place_into(gm, sc, model, scratch, states[k], roots)
        models.append(model)
    return models, states


def _stop_of_chunk(s_k, st, w, surface, rebound_speed_mps, terminate) -> tuple[int, str]:
    """:func:`_stop_in_chunk`, answered by the compiled screen where it decides (no stop in the
    chunk, or a certain first rebound) and by numpy's test where it does not."""
    if not terminate:
        return s_k.shape[0], "duration"
    rebound, unclear, _, _ = _stop_screen(
        s_k, st.pos_adr, st.vel_adr, st.normal, w, surface, rebound_speed_mps, STOP_MARGIN,
        math.nan,
    )  # fmt: skip
    if rebound >= 0:
        return rebound + 1, "rebound"
    if unclear >= 0:
        return _stop_in_chunk(s_k, st, w, surface, rebound_speed_mps, True)
    return s_k.shape[0], "duration"


def _roll_out(
    gm: GeneratedModel,
    st: _Setup,
    scenarios: list,
    nthreads: int,
    record_every: int,
    terminate: bool,
) -> tuple[list[tuple], float]:
    """Step every scenario chunk by chunk in one ``mujoco.rollout`` until each has stopped (rebound,
    separation or its duration). Returns per scenario (sensor rows kept, their times, status,
    physics steps taken), and the rollout's wall-clock time (s).

    Whole chunks in ``mujoco.rollout``'s own threads, the stop found afterwards: how batches ran
    before the serial run, kept as the reference it is tested against bit for bit
    (``tests/test_sim_serial.py``); batches now run :func:`_roll_out_threads`, which simulates
    no steps past the stop."""
    net, model = gm.network, gm.model
    dt = float(model.opt.timestep)
    nb = len(scenarios)
    models, states = _place_batch(gm, scenarios)
    max_steps = np.array([int(math.ceil(sc.duration_s / dt - 1e-9)) for sc in scenarios])
    chunk = max(1, int(round(CHUNK_S / dt)))
    datas = [mujoco.MjData(model) for _ in range(max(1, nthreads))]
    sens_chunks: list[list] = [[] for _ in range(nb)]
    time_chunks: list[list] = [[] for _ in range(nb)]
    done = np.zeros(nb, bool)
    status = ["duration"] * nb
    steps_run = np.zeros(nb, int)
    stop_step = max_steps.copy()
    w = net.mass / net.mass.sum()
    surface = float(st.node_radius.max())
    out_state = np.empty((0, 0, st.nstate))
    out_sens = np.empty((0, 0, model.nsensordata))
    t0 = time.perf_counter()
    with mujoco.rollout.Rollout(nthread=nthreads) as roll:
        while not done.all():
            active = np.flatnonzero(~done)
            nstep = int(min(chunk, (max_steps[active] - steps_run[active]).max()))
            na = len(active)
            if out_state.shape[:2] != (na, nstep):  # reuse output buffers between chunks
                out_state = np.empty((na, nstep, st.nstate))
                out_sens = np.empty((na, nstep, model.nsensordata))
            state_out, sens = roll.rollout(
                [models[k] for k in active],
                datas,
                states[active],
                nstep=nstep,
                state=out_state,
                sensordata=out_sens,
                skip_checks=True,
            )
            _check_warnings(datas, gm, scenarios[active[0]], dt)
            for a, k in enumerate(active):
                if not np.all(np.isfinite(state_out[a])):
                    raise SimulationError(
                        _unstable_message(
                            "the state became NaN/inf", scenarios[k], dt, steps_run[k] * dt, net
                        )
                    )
                take, status[k] = _stop_of_chunk(
                    sens[a], st, w, surface, scenarios[k].rebound_speed_mps, terminate
                )
                take = _keep_chunk(
                    sens[a],
                    take,
                    steps_run[k],
                    max_steps[k],
                    record_every,
                    status[k],
                    dt,
                    sens_chunks[k],
                    time_chunks[k],
                )
                steps_run[k] += take
                states[k] = state_out[a, take - 1].copy()
                if status[k] != "duration" or steps_run[k] >= max_steps[k]:
                    done[k] = True
                    stop_step[k] = steps_run[k]
    return list(zip(sens_chunks, time_chunks, status, stop_step)), time.perf_counter() - t0


def _roll_out_law(
    gm: GeneratedModel,
    st: _Setup,
    scenarios: list,
    nthreads: int,
    record_every: int,
    terminate: bool,
) -> tuple[list[tuple], float]:
    """:func:`_roll_out` for strings on a tabulated law, one scenario after another on this thread.

    MuJoCo's tendon springs are linear, so the law's tension T = A sigma(eps, history)
    (forces.law_stress, evaluated as forces.LawTension) is applied by a force actuator on each
    string tendon with ctrl = -T, set every step between ``mj_step1`` (positions and velocities,
    so the tendon lengths are the step's own) and ``mj_step2``; the tendon keeps its linear damper.
    The history (eps_max, broken) takes in each step's strain after its force is set, as the node
    model's solver does between steps and as ``forces.law_history`` replays it on the samples. A
    Python loop per step replaces the native rollout (``nthreads`` unused)."""
    net, model = gm.network, gm.model
    law = net.string_law
    strings = net.strings
    tendon = gm.string_tendon[strings]
    act = np.array([gm.actuators[law_actuator_name(net, int(m))] for m in strings])
    area, rest = net.area[strings], net.rest_length[strings]
    tension = LawTension(law)
    dt = float(model.opt.timestep)
    w = net.mass / net.mass.sum()
    surface = float(st.node_radius.max())
    chunk = max(1, int(round(CHUNK_S / dt)))
    runs = []
    t0 = time.perf_counter()
    for sc in scenarios:
        m_k, state = place(gm, sc)
        data = mujoco.MjData(m_k)
        mujoco.mj_setState(m_k, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        max_steps = int(math.ceil(sc.duration_s / dt - 1e-9))
        sens_rows: list = []
        times: list = []
        status, steps_run, eps_max, broken = "duration", 0, None, None
        buf = np.empty((chunk, m_k.nsensordata))
        while steps_run < max_steps:
            nstep = min(chunk, max_steps - steps_run)
            for k in range(nstep):
                mujoco.mj_step1(m_k, data)
                eps = (data.ten_length[tendon] - rest) / rest
                if eps_max is None:
                    eps_max, broken = eps.copy(), eps >= law.break_strain
                data.ctrl[act] = -area * tension(eps, eps_max, broken)
                mujoco.mj_step2(m_k, data)
                eps_max = np.maximum(eps_max, eps)
                broken = eps_max >= law.break_strain
                buf[k] = data.sensordata
            if not np.all(np.isfinite(buf[:nstep])):
                raise SimulationError(
                    _unstable_message("the state became NaN/inf", sc, dt, steps_run * dt, net)
                )
            _check_warnings([data], gm, sc, dt)
            take, status = _stop_in_chunk(
                buf[:nstep], st, w, surface, sc.rebound_speed_mps, terminate
            )
            take = _keep_chunk(
                buf[:nstep], take, steps_run, max_steps, record_every, status, dt, sens_rows, times
            )
            steps_run += take
            if status != "duration":
                break
        runs.append((sens_rows, times, status, steps_run))
    return runs, time.perf_counter() - t0


def _stop_in_chunk(
    s_k: np.ndarray,
    st: _Setup,
    w: np.ndarray,
    surface: float,
    rebound_speed_mps: float,
    terminate: bool,
) -> tuple[int, str]:
    """Where a scenario stops within a chunk of sensor rows (the state before each step): (steps
    to keep, status) at the first rebound (centre-of-mass normal speed reaching the rebound
    speed) or separation (moving away with no node in contact), the node model's events; the
    whole chunk and "duration" otherwise, or when ``terminate`` is off."""
    x = s_k[:, st.pos_adr]  # (nstep, N, 3)
    v = s_k[:, st.vel_adr]
    vn = (v @ st.normal) @ w  # centre-of-mass normal velocity
    pen = surface - x @ st.normal  # > 0: node in contact
    hit = np.flatnonzero(vn >= rebound_speed_mps) if terminate else []
    if len(hit):
        return int(hit[0]) + 1, "rebound"
    if terminate:
        away = vn > 0.0
        sep = np.flatnonzero(away & (pen.max(axis=1) < 0.0))
        if len(sep):
            return int(sep[0]) + 1, "separation"
    return s_k.shape[0], "duration"


def _keep_chunk(
    s_k: np.ndarray,
    take: int,
    steps_run: int,
    max_steps: int,
    record_every: int,
    status: str,
    dt: float,
    sens: list,
    times: list,
) -> int:
    """Append the chunk's rows to keep to ``sens`` and their times to ``times``: every
    record_every-th step of the whole run, and always the run's last one. Returns the steps the
    chunk takes (``take``, not past the duration)."""
    take = min(take, max_steps - steps_run)
    first = (-steps_run) % record_every
    sens.append(s_k[first:take:record_every].copy())  # the buffer is reused next chunk
    times.append((steps_run + np.arange(first, take, record_every)) * dt)
    if (
        record_every > 1
        and (take - 1 - first) % record_every
        and (status != "duration" or steps_run + take >= max_steps)
    ):
        sens.append(s_k[take - 1 : take].copy())
        times.append(np.array([(steps_run + take - 1) * dt]))
    return take


def _member_trajectory(
    gm: GeneratedModel,
    st: _Setup,
    sc: Scenario,
    sens_chunks: list,
    time_chunks: list,
    status: str,
    steps: int,
    record_every: int,
    check_energy: bool,
    batch: dict,
) -> Trajectory:
    """One scenario's trajectory from its kept sensor rows (energy-checked), with MuJoCo's own
    joint moments."""
    net = gm.network
    dt = float(gm.model.opt.timestep)
    surface = float(st.node_radius.max())
    s_all = sens_chunks[0] if len(sens_chunks) == 1 else np.concatenate(sens_chunks, axis=0)
    t = time_chunks[0] if len(time_chunks) == 1 else np.concatenate(time_chunks)
    # Fancy indexing, not np.take: the arrays' memory layout decides the summation order of
    # later reductions (a node mean over 12 rows), so a change here moves last bits.
    x = s_all[:, st.pos_adr]
    v = s_all[:, st.vel_adr]
    found = s_all[:, st.con_found] > 0
    fc = -s_all[:, st.con_force] * found[..., None]  # sensor: force of node on obstacle
    # One C-ordered copy for the compiled kernels (energy, centre joints), which read values
    # only; each would otherwise copy x and v itself. The energy's numpy form (a
    # string law, or samples that are not every step) keeps the layout it always saw.
    xc, vc = np.ascontiguousarray(x), np.ascontiguousarray(v)
    compiled = net.string_law is None and record_every == 1
    if check_energy:
        _check_energy(net, sc, *((xc, vc) if compiled else (x, v)), t, surface, dt,
                      consecutive=record_every == 1)  # fmt: skip
    all_ball = len(st.ball) == len(net.joints)
    extras = {
        "timestep_s": dt,
        "steps": int(steps),
        "record_every": record_every,
        "node_surface_offset_m": surface,
        **batch,
    }
    if len(st.ball):
        extras["joint_moment_source"] = (
            "mujoco ball joints (spring + damper, bending part)"
            if all_ball
            else "mujoco ball joints (spring + damper, bending part); centre joints: "
            "node-model formula on mujoco node states"
        )
    moment = _joint_moment_history(net, st, s_all, xc, vc)
    kw = dict(
        scenario=sc,
        backend="mujoco",
        solve_time_s=batch["batch_wall_clock_s"] / batch["batch_size"],
        status=status,
        extras=extras,
    )
    return Trajectory.from_states(net, t, x, v, fc, joint_moment=moment, **kw)


def _joint_moment_history(
    net: Network, st: _Setup, s_all: np.ndarray, x: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """(T, J) joint moments: every joint with a MuJoCo ball joint gets the moment MuJoCo applied,
    not the node model's formula evaluated on MuJoCo's node states: the two damp the joints
    differently (see docs/mujoco_backend.md, "Cross-check"), and a stress analysis of a MuJoCo run
    should see MuJoCo's. The prop guard's six centre joints have no one-to-one MuJoCo joint (a
    star of hinges stands for them): their moments are the node model's formula on MuJoCo's node
    states."""
    moment = np.zeros((len(x), len(net.joints)))
    if len(st.ball) != len(net.joints):
        other = np.setdiff1d(np.arange(len(net.joints)), st.ball)
        moment[:, other] = joint_moments(_joints_only(net, other), x, v)[0]
    if len(st.ball):
        moment[:, st.ball] = _ball_moments_from_rows(net, st, s_all)
    return moment


def _check_energy(
    net: Network,
    sc: Scenario,
    x: np.ndarray,
    v: np.ndarray,
    t: np.ndarray,
    surface: float,
    dt: float,
    consecutive: bool,
) -> None:
    """Raise if the energy grows by more than ENERGY_GROWTH_TOLERANCE of its initial value.

    Always checked: the modified energy semi-implicit Euler conserves (``energy(...,
    euler_step_s=dt)``); it grows only where the step is really unstable. Above the step rule
    (``timestep_for``) the plain energy is checked too, as a guard on accuracy: its O(omega dt)
    oscillation within a contact is small at the rule's step, except when every node hits at once
    (the prop guard landing flat: 2.7 % at the rule's 2 us, a bounded oscillation, not growth)."""
    checks = [(True, "modified (semi-implicit Euler) energy")]
    if dt > timestep_for(net, sc.obstacle_stiffness_N_per_m) * (1.0 + 1e-9):
        checks.append((False, "total energy"))
    for modified, label in checks:
        e = energy(
            net,
            x,
            v,
            sc.obstacle_stiffness_N_per_m,
            sc.normal,
            surface,
            sc.gravity,
            euler_step_s=dt if modified else 0.0,
            consecutive_steps=consecutive,
        )
        growth = (e.max() - e[0]) / e[0]  # e[0] > 0: kinetic + pre-stress energy
        if growth > ENERGY_GROWTH_TOLERANCE:
            when = t[int(np.argmax(e))]
            raise SimulationError(
                _unstable_message(
                    f"the {label} grew by {growth * 100:.1f} % (to t = {when * 1e3:.3f} ms)",
                    sc,
                    dt,
                    when,
                    net,
                )
            )


def _check_warnings(datas, gm: GeneratedModel, scenario: Scenario, dt: float) -> None:
    for d in datas:
        counts = d.warning.number
        if counts.any():
            i = int(np.flatnonzero(counts)[0])
            name = mujoco.mjtWarning(i).name
            raise SimulationError(
                _unstable_message(
                    f"MuJoCo warning {name} (index {d.warning[i].lastinfo})",
                    scenario,
                    dt,
                    d.time,
                    gm.network,
                )
            )


def _unstable_message(what: str, scenario: Scenario, dt: float, t: float, net: Network) -> str:
    """What went unstable and what to change: above the step rule's value
    (:func:`~tensegrity_mj.mjcf.timestep.timestep_for`, stable by measurement) the rule's value
    itself, which leaving ``--timestep`` out uses; at or below it, half the step."""
    rule = timestep_for(net, scenario.obstacle_stiffness_N_per_m)
    if dt > rule * (1.0 + 1e-9):
        change = (
            f"reduce the timestep to the step rule's stable value for this design and obstacle, "
            f"{rule * 1e6:g} us: leaving --timestep out uses it (timestep=None in simulate())"
        )
    else:
        change = (
            f"this is at or below the step rule's value ({rule * 1e6:g} us), so halve it "
            f"(--timestep {dt / 2:.3g} on the command line, timestep={dt / 2:.3g} in simulate())"
        )
    return (
        f"MuJoCo {scenario.kind} at {scenario.speed_mps:g} m/s went unstable: {what} at t = "
        f"{t * 1e3:.3f} ms with timestep {dt * 1e6:g} us; {change}; or lower the obstacle "
        f"stiffness ({scenario.obstacle_stiffness_N_per_m:.3g} N/m, "
        "collision.obstacle_stiffness_N_per_m)"
    )
