"""The serial MuJoCo run (``simulate``, ``simulate_batch(nthread=0)``): the same rows, stops and
trajectories as the batched rollout to the bit, the cached model left as it was, and the compiled
stop screen deciding only where numpy's test cannot decide otherwise."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest

from tensegrity_mj.frames import parse_attitude
from tensegrity_mj.network import build_network
from tensegrity_mj.scenario import drop_scenario, wall_scenario
from tensegrity_mj.sim import model_for, place, simulate, simulate_batch
from tensegrity_mj.sim.scenarios import (
    STOP_MARGIN,
    _setup,
    _stop_in_chunk,
    _stop_of_chunk,
    _stop_screen,
)

ARRAYS = ("t", "x", "v", "member_tension", "member_damping", "joint_moment", "contact_force")


def _same(a, b) -> None:
    assert (a.status, a.extras["steps"], len(a.t)) == (b.status, b.extras["steps"], len(b.t))
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


@pytest.fixture(scope="module")
def cases(ref, table1_spec, exp_spec):
    """A rebound on the wall (tensegrity), a separation (the prop guard at 8 m/s pitched), a
    rebound from the ground (gravity on)."""
    spec, net = ref
    return [
        (net, wall_scenario(spec, 5.0, parse_attitude("yaw=-90,roll=45"))),
        (build_network(table1_spec, "prop_guard"),
         wall_scenario(table1_spec, 8.0, parse_attitude("pitch=-20"))),
        (build_network(exp_spec, "tensegrity"),
         drop_scenario(exp_spec, height_m=3.25, attitude=parse_attitude("roll=0"))),
    ]  # fmt: skip


def _whole_chunks(monkeypatch, net, scenarios, **kw):
    """The reference: a batch by ``scenarios._roll_out`` (whole chunks in ``mujoco.rollout``'s
    own threads, the stop found afterwards), as batches ran before the serial run."""
    from tensegrity_mj.sim import scenarios as module

    with monkeypatch.context() as m:
        m.setattr(module, "_roll_out_threads", module._roll_out)
        return simulate_batch(net, scenarios, nthread=1, **kw)


@pytest.mark.parametrize("record_every", [1, 3])
def test_a_serial_run_is_the_whole_chunk_rollout_to_the_bit(cases, record_every, monkeypatch):
    """The serial path cuts the last chunk at the stop and hands the warm start on between its
    calls; the whole-chunk rollout does neither. Every trajectory array, the status and the
    steps agree exactly, for all three stops; so do a threaded batch's."""
    statuses = []
    for net, sc in cases:
        serial = simulate(net, sc, record_every=record_every)
        (whole,) = _whole_chunks(monkeypatch, net, [sc], record_every=record_every)
        (threaded,) = simulate_batch(net, [sc], nthread=2, record_every=record_every)
        assert serial.extras["nthread"] == 0 and threaded.extras["nthread"] == 1
        _same(serial, whole)
        _same(serial, threaded)
        statuses.append(serial.status)
    assert statuses == ["rebound", "separation", "rebound"]


def test_serial_batches_and_concurrent_runs_agree(cases, monkeypatch):
    """Several scenarios on one thread (the row buffer reused between them), a batch on two
    threads (three scenarios: one thread runs two), the whole-chunk rollout of the batch, and two
    threads of the caller's running the same design at once (one gets the cached workspace, the
    other a private model copy) give the single runs' trajectories."""
    net, sc = cases[0]
    other = dataclasses.replace(sc, speed_mps=3.0, attitude=parse_attitude("yaw=10,pitch=20"))
    third = dataclasses.replace(sc, speed_mps=7.0, attitude=parse_attitude("roll=0"))
    batch = [sc, other, third]
    singles = [simulate(net, s) for s in batch]
    for runs in (
        simulate_batch(net, batch, nthread=0),
        simulate_batch(net, batch, nthread=2),
        _whole_chunks(monkeypatch, net, batch),
    ):
        for a, b in zip(singles, runs, strict=True):
            _same(a, b)
    singles = singles[:2]
    out: dict = {}

    def run(k, s):
        out[k] = simulate(net, s)

    threads = [threading.Thread(target=run, args=(k, s)) for k, s in enumerate((sc, other))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for k, a in enumerate(singles):
        _same(a, out[k])


def test_a_run_leaves_the_cached_model_as_it_was(ref):
    """The serial run places the quadcopter chains' gimbal roots on ``gm.model`` itself and puts
    them back: body poses bit for bit; ``place`` still answers with a placed copy."""
    spec, net = ref
    sc = wall_scenario(spec, 5.0, parse_attitude("yaw=-90,roll=45"))
    gm = model_for(net, sc)
    model, pos, quat = gm.model, gm.model.body_pos.copy(), gm.model.body_quat.copy()
    assert gm.info.get("gimbal_roots")  # the case has roots placed through the model
    simulate(net, sc)
    assert gm.model is model
    np.testing.assert_array_equal(gm.model.body_pos, pos)
    np.testing.assert_array_equal(gm.model.body_quat, quat)
    placed, _ = place(gm, sc)
    assert placed is not gm.model and not np.array_equal(placed.body_pos, pos)


def _rows(gm, st, vn, pen):
    """Sensor rows whose nodes all move at normal speed ``vn`` (T,) and sit ``pen`` (T,) inside
    the obstacle (negative: outside)."""
    rows = np.zeros((len(vn), gm.model.nsensordata))
    surface = float(st.node_radius.max())
    rows[:, st.vel_adr] = vn[:, None, None] * st.normal
    rows[:, st.pos_adr] = (surface - pen)[:, None, None] * st.normal
    return rows


def test_the_stop_screen_decides_as_numpys_test(ref):
    """On rows built to cross the rebound speed, to separate, to separate and then rebound
    within one chunk (numpy's test reports the rebound), and with a speed exactly at the rebound
    speed, the screen (:func:`_stop_of_chunk`: the screen, numpy's test where it cannot decide)
    answers as numpy's test does on every tail of the chunk."""
    spec, net = ref
    sc = wall_scenario(spec, 5.0, parse_attitude("yaw=-90,roll=45"))
    gm = model_for(net, sc)
    st = _setup(gm, sc)
    w = net.mass / net.mass.sum()
    surface = float(st.node_radius.max())
    reb = sc.rebound_speed_mps
    t = np.arange(125)
    inside = np.full(125, 1e-4)
    shapes = {
        "rebound": (np.linspace(-0.3, 0.2, 125), inside),
        "none": (np.linspace(-0.3, 0.05, 125), inside),
        "separation": (np.linspace(-0.1, 0.05, 125), np.where(t < 80, 1e-4, -1e-4)),
        "separation, then rebound": (np.linspace(-0.1, 0.2, 125), np.where(t < 40, 1e-4, -1e-4)),
        "at the rebound speed": (np.where(t < 60, -0.2, reb), inside),
    }
    expected = {
        "rebound": "rebound", "none": "duration", "separation": "separation",
        "separation, then rebound": "rebound", "at the rebound speed": "rebound",
    }  # fmt: skip
    for name, (vn, pen) in shapes.items():
        rows = _rows(gm, st, vn, pen)
        for start in range(0, 125, 25):  # the chunk seen from several call boundaries
            got = _stop_of_chunk(rows[start:], st, w, surface, reb, True)
            assert got == _stop_in_chunk(rows[start:], st, w, surface, reb, True), (name, start)
        assert _stop_of_chunk(rows, st, w, surface, reb, True)[1] == expected[name], name
    exact = _stop_screen(_rows(gm, st, np.full(3, reb), inside[:3]), st.pos_adr, st.vel_adr,
                         st.normal, w, surface, reb, STOP_MARGIN, np.nan)  # fmt: skip
    assert exact[:2] == (-1, 0)  # within the margin of the rebound speed: numpy decides


def test_the_compiled_ball_moments_are_numpys_to_the_bit(ref):
    """The joint moments read straight from the sensor rows (compiled, numpy's arctan2) equal
    :func:`ball_joint_moments` on the gathered columns bit for bit: on random rotations with
    either sign of w, a zero w, the identity (no rotation: |v| = 0), random rates and random
    piece axes (the model's are all along y, where the twist removal zeroes a component)."""
    from tensegrity_mj.sim.scenarios import _ball_moments_from_rows, ball_joint_moments

    spec, net = ref
    sc = wall_scenario(spec, 5.0, parse_attitude("yaw=-90,roll=45"))
    gm = model_for(net, sc)
    rng = np.random.default_rng(3)
    axes = rng.standard_normal((len(net.joints), 3))
    st = dataclasses.replace(
        _setup(gm, sc), ball_axis=axes / np.linalg.norm(axes, axis=-1, keepdims=True)
    )
    assert len(st.ball) == len(net.joints)
    rows = rng.standard_normal((256, gm.model.nsensordata))
    rows *= np.exp(3.0 * rng.standard_normal(rows.shape))  # rates over many decades
    quat = rng.standard_normal((256, len(st.ball), 4))
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    quat[0] = [1.0, 0.0, 0.0, 0.0]
    quat[1, :, 0] = 0.0
    quat[2, :, 0] = -np.abs(quat[2, :, 0])
    rows[:, st.ball_quat] = quat
    got = _ball_moments_from_rows(net, st, rows)
    want = ball_joint_moments(net, rows[:, st.ball_quat], rows[:, st.ball_vel], st.ball_axis,
                              st.ball)  # fmt: skip
    assert np.array_equal(got, want)
    assert np.all(got > 0)
