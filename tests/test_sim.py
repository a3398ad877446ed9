"""MuJoCo wall and drop scenarios: conservation laws, impulse balance, terminal conditions,
instability detection and the batch API."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tensegrity_mj.errors import SimulationError
from tensegrity_mj.frames import parse_attitude
from tensegrity_mj.mjcf.timestep import timestep_for
from tensegrity_mj.network import build_network
from tensegrity_mj.scenario import drop_scenario, wall_scenario
from tensegrity_mj.sim import energy, simulate, simulate_batch
from tensegrity_mj.spec import load_spec


@pytest.fixture(scope="module")
def wall_traj(ref):
    spec, net = ref
    return simulate(net, wall_scenario(spec, 5.0, parse_attitude("yaw=-90,roll=45")))


def test_default_timestep_rule(ref):
    spec, net = ref
    assert timestep_for(net, spec.collision.obstacle_stiffness_N_per_m) == pytest.approx(4e-6)


def test_wall_trajectory_shape_and_status(ref, wall_traj):
    net = ref[1]
    tr = wall_traj
    assert tr.backend == "mujoco" and tr.status == "rebound"
    assert tr.x.shape == (len(tr.t), net.n_nodes, 3) and tr.member_tension.shape == (
        len(tr.t),
        net.n_members,
    )
    # Rebound: the centre of mass leaves the wall at the spec's rebound speed, not before.
    vn = tr.com_velocity[:, 0]
    assert vn[-1] >= net.spec.collision.rebound_speed_mps > vn[-2]
    assert vn[0] == pytest.approx(-5.0)


def test_wall_impulse_equals_momentum_change(ref, wall_traj):
    """Sum of the contact-sensor forces over time equals the change of momentum (the contact
    readout is MuJoCo's actual constraint force), and the frictionless wall pushes only along x."""
    net = ref[1]
    tr = wall_traj
    dt = tr.extras["timestep_s"]
    impulse = tr.contact_force.sum(axis=(0, 1)) * dt
    dp = net.total_mass * (tr.com_velocity[-1] - tr.com_velocity[0])
    # Sensor data are the forces acting during each step; the last step's force is in the sample.
    assert impulse[0] == pytest.approx(dp[0], rel=2e-3)
    assert np.abs(tr.contact_force[..., 1:]).max() < 1e-9 * np.abs(tr.contact_force).max()
    # Momentum across the wall is conserved to the integrator's accuracy in joint coordinates.
    np.testing.assert_allclose(tr.com_velocity[:, 1:], 0.0, atol=5e-4)


def test_undamped_energy_is_conserved(ref):
    """Damping off: total mechanical energy (kinetic + members + joints + penalty contact) stays
    within 1.5 % at the default step through the whole collision."""
    spec, net = ref
    net0 = dataclasses.replace(
        net, damping=np.zeros_like(net.damping), joint_damping=np.zeros_like(net.joint_damping)
    )
    sc = wall_scenario(spec, 5.0, parse_attitude("yaw=-90,roll=45"), duration_s=0.006)
    tr = simulate(net0, sc)
    e = energy(
        net0,
        tr.x,
        tr.v,
        sc.obstacle_stiffness_N_per_m,
        sc.normal,
        tr.extras["node_surface_offset_m"],
    )
    assert np.abs(e / e[0] - 1.0).max() < 0.015


def test_too_large_timestep_raises_with_advice(ref):
    spec, net = ref
    sc = wall_scenario(spec, 5.0, parse_attitude("yaw=-90,roll=45"), duration_s=0.002)
    with pytest.raises(SimulationError, match="reduce the timestep"):
        simulate(net, sc, timestep=16e-6)


def test_drop_rebounds_and_impulse_includes_gravity():
    spec = load_spec("experimental_vehicle")
    net = build_network(spec)
    sc = drop_scenario(spec, height_m=2.0, attitude=parse_attitude("roll=30,pitch=20"))
    tr = simulate(net, sc)
    assert tr.status == "rebound"
    dt = tr.extras["timestep_s"]
    impulse_z = tr.contact_force[..., 2].sum() * dt - net.total_mass * 9.81 * len(tr.t) * dt
    dp = net.total_mass * (tr.com_velocity[-1, 2] - tr.com_velocity[0, 2])
    assert impulse_z == pytest.approx(dp, rel=3e-3)
    # Ground friction acts (spec ground_friction) but stays inside the friction cone.
    fc = tr.contact_force
    tang = np.linalg.norm(fc[..., :2], axis=-1)
    assert np.all(tang <= sc.friction * fc[..., 2] * (1 + 1e-6) + 1e-9)


def test_batch_matches_single_runs(ref):
    spec, net = ref
    scs = [
        wall_scenario(spec, 5.0, parse_attitude(a), duration_s=0.003)
        for a in ("yaw=-90,roll=45", "pitch=30")
    ]
    batch = simulate_batch(net, scs, nthread=2)
    for sc, tb in zip(scs, batch):
        ts = simulate(net, sc)
        assert len(ts.t) == len(tb.t)
        np.testing.assert_array_equal(ts.x, tb.x)


def test_bad_scenario_type_is_rejected(ref):
    with pytest.raises(ValueError, match="Scenario"):
        simulate_batch(ref[1], ["wall"])


def test_reported_bending_moment_is_mujocos_ball_joint_moment(ref, wall_traj):
    """Joint moments of a MuJoCo trajectory are what its ball joints apply: xi * theta for a
    bend theta, plus c * omega for a bending rate, with any twist about the child piece removed."""
    from tensegrity_mj.sim.scenarios import ball_joint_moments

    net = ref[1]
    assert wall_traj.extras["joint_moment_source"].startswith("mujoco ball joints")
    j = len(net.joints)
    axis = np.tile([0.0, 1.0, 0.0], (j, 1))  # child piece along y
    theta = 0.03
    bend = np.tile([np.cos(theta / 2), np.sin(theta / 2), 0.0, 0.0], (j, 1))  # about x
    twist = np.tile([np.cos(0.2 / 2), 0.0, np.sin(0.2 / 2), 0.0], (j, 1))  # about y
    zero = np.zeros((j, 3))
    np.testing.assert_allclose(
        ball_joint_moments(net, bend, zero, axis), net.joint_stiffness * theta, rtol=1e-12
    )
    np.testing.assert_allclose(ball_joint_moments(net, twist, zero, axis), 0.0, atol=1e-12)
    rate = np.tile([0.0, 0.0, 2.0], (j, 1))  # bending rate about z
    np.testing.assert_allclose(
        ball_joint_moments(net, np.tile([1.0, 0, 0, 0], (j, 1)), rate, axis),
        net.joint_damping * 2.0,
        rtol=1e-12,
    )


def test_an_unstable_run_leaves_no_mujoco_log_in_the_working_folder(tmp_path, monkeypatch, ref):
    """MuJoCo's own warning handler would append to MUJOCO_LOG.TXT in the working directory; the
    sandbox routes its warnings to logging and stops with its own message (issue 12, item 9)."""
    import logging

    from tensegrity_mj.errors import SimulationError
    from tensegrity_mj.scenario import wall_scenario
    from tensegrity_mj.sim import simulate

    spec, net = ref
    monkeypatch.chdir(tmp_path)
    logging.getLogger("tensegrity_mj.mujoco").setLevel(logging.DEBUG)
    with pytest.raises(SimulationError, match="BADQACC"):
        simulate(net, wall_scenario(spec), timestep=5e-3)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_the_collision_model_reads_no_imu_and_steps_as_with_it(ref):
    """The collision model carries no IMU sensor (its accelerometer would make MuJoCo run
    mj_rnePostConstraint every step) and no propeller actuator (a site transmission each, its
    Jacobian every step), and its motion is the flight model's to the bit: the same 1000 steps
    of the generator's model with the IMU and the eight actuators give the same qpos and qvel."""
    import mujoco

    from tensegrity_mj.mjcf import generate
    from tensegrity_mj.sim import model_for, place
    from tensegrity_mj.sim.scenarios import IMU_SENSORS

    spec, net = ref
    scen = wall_scenario(spec, 5.0, parse_attitude("yaw=-90,roll=45"))
    gm = model_for(net, scen)
    names = {
        mujoco.mj_id2name(gm.model, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(gm.model.nsensor)
    }
    assert not names & set(IMU_SENSORS) and "node0_contact" in names
    assert gm.model.nu == 0 and len(gm.prop_actuator) == 0 and gm.actuators == {}
    model, state = place(gm, scen)
    with_imu = generate(
        net, "flexible", "wall", timestep=gm.model.opt.timestep,
        obstacle_stiffness_N_per_m=scen.obstacle_stiffness_N_per_m, friction=0.0, node_sensors=True,
        gravity=scen.gravity,
    ).model  # fmt: skip
    assert {
        mujoco.mj_id2name(with_imu, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(with_imu.nsensor)
    } >= set(IMU_SENSORS)
    assert with_imu.nu == 8
    with_imu.body_pos[:], with_imu.body_quat[:] = model.body_pos, model.body_quat  # placed alike
    runs = []
    for m in (model, with_imu):
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        contacts = 0
        for _ in range(20):
            mujoco.mj_step(m, d, nstep=50)
            contacts = max(contacts, d.ncon)
        runs.append((d.qpos.copy(), d.qvel.copy(), contacts))
    assert runs[0][2] > 0 and runs[1][2] > 0  # the nodes touched the wall
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
