"""The structural verdict of a mission collision (tensegrity_mj.mission.verdict, issue 15 item 5)
agrees with the direct collision run it poses, on both backends, and is invariant to how the
hit is oriented in the world."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tensegrity_mj.backends import make_options
from tensegrity_mj.checks import STRUCTURAL, check_names
from tensegrity_mj.collision import run_collision
from tensegrity_mj.frames import attitude_matrix
from tensegrity_mj.mission.verdict import pose_scenario, structural_verdict
from tensegrity_mj.network import build_network
from tensegrity_mj.scenario import drop_scenario, wall_scenario


@pytest.fixture(scope="module")
def exp(exp_spec):
    return exp_spec, build_network(exp_spec)


def direct_utilisation(report) -> dict:
    """Utilisation from the report's margins (margin = allowable / (factor peak) - 1)."""
    structural = check_names(STRUCTURAL)
    return {k: 1.0 / (1.0 + c.margin) for k, c in report.checks.items() if k in structural}


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_head_on_trunk_hit_is_the_wall_case(exp, backend):
    spec, net = exp
    sc = wall_scenario(spec, 5.0)
    _, report = run_collision(net, sc, backend)
    expected = direct_utilisation(report)
    v = structural_verdict(net, [-5.0, 0.0, 0.0], sc.attitude, [1.0, 0.0, 0.0], backend=backend)
    assert v.utilisation.keys() == expected.keys()
    for k, u in expected.items():
        assert v.utilisation[k] == pytest.approx(u, rel=1e-9)
    worst = max(expected, key=expected.get)
    assert v.peak_utilisation == pytest.approx(expected[worst], rel=1e-9)
    assert (v.critical_check, v.critical_member) == (worst, report.checks[worst].member)
    assert v.passed == all(report.checks[k].passed for k in expected)
    assert v.props_inside == report.checks["prop_exposure"].passed
    assert v.min_prop_clearance_m == pytest.approx(report.peaks["min_prop_clearance_m"])
    assert v.all_checks_passed == report.passed
    assert v.normal_speed_mps == 5.0 and v.tangential_speed_mps == 0.0
    assert v.backend == backend and v.wall_time_s > 0 and v.status == report.info["status"]


def test_ground_hit_is_the_drop_case(exp):
    spec, net = exp
    _, report = run_collision(net, drop_scenario(spec, speed_mps=3.0))
    v = structural_verdict(net, [0.0, 0.0, -3.0], [1.0, 0.0, 0.0, 0.0], [0, 0, 1], "ground")
    assert v.scenario["kind"] == "drop" and v.scenario["gravity"] is True
    for k, u in direct_utilisation(report).items():
        assert v.utilisation[k] == pytest.approx(u, rel=1e-9)


def test_slow_hit_passes_and_fast_hit_fails_as_the_direct_runs_say(exp):
    spec, net = exp
    att = wall_scenario(spec).attitude
    passed = {}
    for speed in (1.0, 15.0):
        _, report = run_collision(net, wall_scenario(spec, speed))
        v = structural_verdict(net, [-speed, 0.0, 0.0], att, [1.0, 0.0, 0.0])
        assert v.passed == all(
            c.passed for k, c in report.checks.items() if k in check_names(STRUCTURAL)
        )
        assert v.peak_utilisation == pytest.approx(max(direct_utilisation(report).values()))
        passed[speed] = v.passed
    assert passed == {1.0: True, 15.0: False}


def test_utilisation_grows_with_the_approach_speed(exp):
    _, net = exp
    u = [
        structural_verdict(net, [-s, 0.0, 0.0], np.eye(3), [1.0, 0.0, 0.0]).peak_utilisation
        for s in (1.0, 2.0, 4.0, 8.0)
    ]
    assert all(b > a for a, b in zip(u, u[1:]))
    # Roughly linear in speed for a linear spring network (peak force ~ v sqrt(k m)); a preload
    # offset keeps the ratio below 2 for a doubled speed.
    assert 1.3 < u[3] / u[2] < 2.0


def test_the_world_orientation_of_the_hit_does_not_matter(exp):
    """A trunk met along +y with the vehicle yawed by 90 deg is the same hit as one along +x; a
    slide along the (frictionless) trunk adds nothing; quaternion and matrix agree."""
    spec, net = exp
    # At a tight tolerance, so that the invariance is asserted rather than the step sequence: at
    # rtol 1e-3 (the default until 2026-12-24) a last-bit change of the initial state (the
    # quaternion's rounding) moves the adaptive Radau steps and a peak by up to 2.6e-4 (MuJoCo
    # 4.2.0's mju_mat2Quat, 2026-12-24); at rtol 1e-7 the four hits agree to 1.5e-7.
    tight = make_options("analytic", rtol=1e-7, atol_m=1e-10)
    att = attitude_matrix(20.0, 35.0, -10.0)
    base = structural_verdict(net, [-4.0, 0.0, 0.0], att, [1.0, 0.0, 0.0], options=tight)
    turned = structural_verdict(
        net,
        [0.0, -4.0, 0.0],
        attitude_matrix(90.0, 0.0, 0.0) @ att,
        [0.0, 1.0, 0.0],
        options=tight,
    )
    sliding = structural_verdict(net, [-4.0, 1.5, 0.0], att, [2.0, 0.0, 0.0], options=tight)
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, att.ravel())
    from_quat = structural_verdict(net, [-4.0, 0.0, 0.0], q, [1.0, 0.0, 0.0], options=tight)
    for other in (turned, sliding, from_quat):
        for k, u in base.utilisation.items():
            assert other.utilisation[k] == pytest.approx(u, rel=1e-5)
    assert sliding.tangential_speed_mps == pytest.approx(1.5)
    assert sliding.speed_mps == pytest.approx(np.hypot(4.0, 1.5))


def test_a_head_on_trunk_from_the_other_side_keeps_gravity_vertical(exp):
    """A trunk met moving +x (normal -x) turns the frame by a yaw, so the vertical stays the
    vertical (it matters for a wall case only through the attitude, which turns with it)."""
    _, net = exp
    sc, _ = pose_scenario(net, [3.0, 0.0, 0.0], np.eye(3), [-1.0, 0.0, 0.0])
    assert sc.kind == "wall"
    np.testing.assert_allclose(sc.attitude[:, 2], [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(sc.attitude @ [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(velocity_mps=[1.0, 0.0, 0.0]), "does not move into the obstacle"),
        (dict(obstacle="rock"), "obstacle 'rock' is unknown"),
        (dict(attitude=[1.0, 1.0, 0.0, 0.0]), "unit"),
        (dict(normal=[0.0, 0.0, 0.0]), "no direction"),
        (dict(velocity_mps=[np.nan, 0.0, 0.0]), "finite"),
        (dict(stiffness_N_per_m=-1.0), "stiffness_N_per_m"),
        (dict(backend="bullet"), "backend 'bullet' is unknown"),
        (dict(body_rate_radps=[0.0, 1.0]), "body_rate_radps"),
    ],
)
def test_bad_inputs_are_refused_with_the_field_named(exp, kwargs, match):
    _, net = exp
    args = dict(velocity_mps=[-2.0, 0.0, 0.0], attitude=np.eye(3), normal=[1.0, 0.0, 0.0])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        structural_verdict(net, **args)
