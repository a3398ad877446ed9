"""The compiled post-processing (member forces, joint moments and angles, lengths, stresses from
loads, propeller clearance, the dense output's reader) against the vectorized numpy it replaced,
and the rod check's critical member when a mirror twin's samples win (docs/stress.md, "The
analysis' cost"; docs/beams.md, "Known defect").

Where the compiled loop does the numpy code's arithmetic in its order the two agree to the bit;
where it cannot (``atan2`` against numpy's ``arctan2``, a dot product summed in another order)
they agree to a few units in the last place, and the tolerance below says how many."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tensegrity_mj import forces, stress
from tensegrity_mj.network import build_network
from tensegrity_mj.spec import load_spec
from tensegrity_mj.study import droplimits


def _states(net, samples=400, spread=3e-3, seed=0):
    """Node states near the design shape: positions spread by ``spread`` m, unit-scale
    velocities."""
    rng = np.random.default_rng(seed)
    x = net.x0_body[None] + spread * rng.normal(size=(samples, net.n_nodes, 3))
    return x, rng.normal(size=(samples, net.n_nodes, 3))


def _nets():
    table1, exp = load_spec("table1"), load_spec("experimental_vehicle")
    return {
        "tensegrity": build_network(table1),
        "prop guard": build_network(table1, "prop_guard"),
        "beams N = 16": build_network(exp.with_rod_segments(16)),
        "string law, cable damping": dataclasses.replace(
            build_network(load_spec("reference_wall").with_string_law("catalog")),
            string_damping_law="cable",
        ),
    }


NETS = _nets()


@pytest.mark.parametrize("name", list(NETS))
def test_member_forces_are_the_numpy_terms_to_the_bit(name):
    """Elastic force, damper force and unit vector of every member, over a history, for one state
    and with a law history given: the compiled loop's numbers are the numpy terms' exactly (the
    same products, sums and quotients in the same order), a string law and the cable damping law
    applied after it as before. The rods alone (dynamic buckling) and the lengths too."""
    net = NETS[name]
    x, v = _states(net, spread=2e-2 if net.string_law is not None else 3e-3)
    d2 = forces.gathered(net, x, v)
    elastic, damping, length, d = forces._member_terms(net, d2)
    got = forces.member_forces(net, x, v)
    for a, b in zip(got, (elastic, damping, d / length[..., None])):
        assert np.array_equal(a, b)
    one = forces._member_terms(net, forces.gathered(net, x[7], v[7]))  # a virgin law line
    assert np.array_equal(forces.member_forces(net, x[7], v[7])[0], one[0])
    assert np.array_equal(forces.rod_forces(net, x), elastic[:, net.rods])
    assert np.array_equal(forces.member_lengths(net, x), net.member_lengths(x))
    if net.string_law is not None:  # a history from elsewhere (the refinement's dense times)
        rng = np.random.default_rng(1)
        eps_max = np.abs(rng.normal(size=(len(x), len(net.strings)))) * 0.02
        law = (eps_max, np.broadcast_to(rng.random((len(x), 1)) < 0.1, eps_max.shape))
        want = forces._member_terms(net, d2, law)[0]
        assert np.array_equal(forces.member_forces(net, x, v, law)[0], want)
        assert not np.array_equal(want, elastic)  # the history mattered


@pytest.mark.parametrize("name", ["tensegrity", "prop guard", "beams N = 16"])
def test_joint_moments_and_angles_agree_with_numpy_to_round_off(name):
    """Moments (straight and angled joints, the blended damping axis) and their end-node forces
    within 1e-14 of the largest value, angles within 2e-15 rad (an angle near pi carries
    4.4e-16 of round-off in either form): ``atan2`` is libm's, not numpy's, and a dot product is
    summed in another order."""
    net = NETS[name]
    x, v = _states(net)
    for a, b in zip(forces.joint_moments(net, x, v), forces.joint_moments_numpy(net, x, v)):
        assert a.shape == b.shape
        assert np.max(np.abs(a - b)) <= 1e-14 * np.max(np.abs(b))
    angles = forces.joint_angles(net, x)
    assert np.max(np.abs(angles - forces.joint_angles_numpy(net, x))) <= 2e-15
    assert np.max(np.abs(angles)) > 1e-4  # the states do bend the joints
    assert forces.joint_angles(net, x[0]).shape == (len(net.joints),)


@pytest.mark.parametrize("name", list(NETS))
def test_stresses_from_loads_are_the_numpy_ones_to_the_bit(name):
    net = NETS[name]
    rng = np.random.default_rng(2)
    tension = 100.0 * rng.normal(size=(300, net.n_members))
    moment = np.abs(rng.normal(size=(300, len(net.joints))))
    got = stress.stress_from_loads(net, tension, moment)
    want = stress.stress_from_loads_numpy(net, tension, moment)
    for a, b in zip(got, want):
        assert np.array_equal(a, b)
    for a, b in zip(stress.stress_from_loads(net, tension[3], moment[3]), want):
        assert np.array_equal(a, b[3])


@pytest.mark.parametrize("name", ["tensegrity", "beams N = 16"])
def test_prop_clearance_agrees_with_numpy_to_round_off(name):
    """The smallest disc clearance of each propeller within 1e-16 m (3e-17 measured: 1e-15 of
    the 15 mm clearances; a clearance is a small difference of two lengths), over states that
    move the shell by 5 mm."""
    net = NETS[name]
    x, _ = _states(net, spread=5e-3)
    got, want = stress.prop_clearance(net, x), stress.prop_clearance_numpy(net, x)
    assert got.shape == want.shape == (len(x), len(net.prop_nodes))
    assert np.max(np.abs(got - want)) <= 1e-16
    assert np.ptp(want) > 1e-3  # the clearances do vary
    assert stress.prop_clearance(net, x[0]).shape == (len(net.prop_nodes),)
    assert stress.prop_clearance(NETS["prop guard"], x[0]) is None


def test_dense_reader_is_the_compiled_runs_dense_output():
    """The compiled reader of the compiled run's pieces gives RadauSolution's states (its einsum
    sums the cubic's terms as (s + s^3) + s^2: bit-identical on this machine; asserted to 1e-15
    of the state's scale), in the (m, N, 3) layout, between samples and at them."""
    from tensegrity_mj.analytic import solver

    captured = {}
    reader = solver._dense_reader

    def spy(dense_sol, n_nodes):
        captured["sol"] = dense_sol
        return reader(dense_sol, n_nodes)

    net = build_network(load_spec("experimental_vehicle"))
    solver._dense_reader = spy
    try:
        traj, _ = droplimits.drop(net, 1.0)
    finally:
        solver._dense_reader = reader
    t = np.union1d(np.linspace(traj.t[0], traj.t[-1], 777), traj.t)
    x, v = traj.dense(t)
    y = np.atleast_2d(captured["sol"](t).T)
    n3 = 3 * net.n_nodes
    for got, want in ((x, y[:, :n3]), (v, y[:, n3:])):
        assert got.shape == (len(t), net.n_nodes, 3) and got.flags.c_contiguous
        assert np.max(np.abs(got.reshape(len(t), -1) - want)) <= 1e-15 * np.max(np.abs(want))
    k = np.searchsorted(t, traj.t)
    assert np.max(np.abs(x[k] - traj.x)) <= 1e-15 * np.max(np.abs(traj.x))


def test_the_rod_check_judges_the_refined_peak_of_a_mirror_twin():
    """The props-up drop of the experimental vehicle as beams (N = 16, safety factor 1) at
    0.4069610978546708 m, a height where the secant limit search landed: the two mirror-image
    pieces rod4_8_76 and rod5_10_91 peak alike, the samples' largest utilisation is rod5_10_91's
    by 1e-13, and the refined peak (0.55 % above every sample, between them) is named on
    rod4_8_76 by the tie rule. The rod check judged rod5_10_91 by its samples: utilisation
    0.9991 where the neighbouring heights give 1.0046. It now judges the refined peak: 1.0046,
    rod4_8_76, within 1e-4 of 0.40697 m's."""
    spec = load_spec("experimental_vehicle")
    beams = droplimits.with_safety_factor(build_network(spec.with_rod_segments(16)), 1.0)
    att = {a.name: a for a in droplimits.drop_attitudes(build_network(spec), 8)}["props-up"]
    found = {}
    for h in (0.4069610978546708, 0.40697):
        _, rep = droplimits.drop(beams, h, att.matrix)
        found[h] = droplimits.check_utilisation(rep, ("rod_strength",))
        check = rep.checks["rod_strength"]
        assert check.member == rep.peak_members["rod"] == "rod4_8_76"
        assert check.peak == rep.peaks["rod_stress_Pa"]
    (u_miss, _, m_miss), (u_next, _, _) = found.values()
    assert m_miss == "rod4_8_76"
    assert u_miss == pytest.approx(u_next, abs=1e-4) and u_miss > 1.004


@pytest.mark.parametrize("unloading", ["linear_set", "elastic"])
def test_the_compiled_string_law_is_law_stress_to_the_bit(unloading):
    """The catalog line's law over strains from slack to past the break, with histories at,
    above and below the strain and broken lines: the stress of ``forces.law_stress`` exactly."""
    law = dataclasses.replace(NETS["string law, cable damping"].string_law, unloading=unloading)
    rng = np.random.default_rng(3)
    eps = 1.2 * law.break_strain * rng.normal(size=(500, 24))
    eps_max = np.maximum(eps, law.break_strain * np.abs(rng.normal(size=eps.shape)))
    eps_max[::3] = eps[::3]
    broken = rng.random(eps.shape) < 0.05
    got = forces.law_stress_value(law, eps, eps_max, broken)
    want = forces.law_stress(law, eps, eps_max, broken)[0]
    assert np.array_equal(got, want)
    assert np.count_nonzero(want) > eps.size // 6  # loaded lines, not only slack or broken ones


def test_mujoco_energy_check_agrees_with_the_numpy_energy():
    """The energy check's compiled kinetic plus potential energy (members, joints, contact,
    gravity; the modified energy's two-sample mean) within 1e-15 of the numpy form's on a MuJoCo
    drop of the experimental vehicle, whose energy grows by 0.3 % in both."""
    from tensegrity_mj.backends import get_backend
    from tensegrity_mj.forces import potential_energy
    from tensegrity_mj.scenario import HalfSpace, drop_scenario
    from tensegrity_mj.sim import scenarios

    spec = load_spec("experimental_vehicle")
    net = build_network(spec)
    sc = drop_scenario(spec, height_m=3.25)
    traj = get_backend("mujoco").simulate(net, sc)
    off = traj.extras["node_surface_offset_m"]
    args = (sc.obstacle_stiffness_N_per_m, sc.normal, off, sc.gravity)
    got = scenarios.energy(net, traj.x, traj.v, *args, traj.extras["timestep_s"], True)
    pe = potential_energy(net, traj.x, (HalfSpace(tuple(sc.normal), off, args[0]),), True,
                          traj.x[:1, :, 2])  # fmt: skip
    want = 0.5 * np.einsum("n,tnk->t", net.mass, traj.v**2) + 0.5 * (pe + np.r_[pe[:1], pe[:-1]])
    assert np.max(np.abs(got - want)) <= 1e-15 * np.max(np.abs(want))
    assert (want.max() - want[0]) / want[0] == pytest.approx(0.0031, abs=2e-4)


def test_candidate_samples_are_numpys_on_plateaus_ties_and_nans():
    """The compiled candidate search names the rows numpy's did: local maxima of any column
    within the margin, a plateau's last row, a rising edge at the last row and a falling one at
    the first, none where a NaN sits (it compares false), and nothing at all when the largest
    value is a NaN."""
    rng = np.random.default_rng(3)
    cases = [rng.normal(size=(300, 7)), np.round(rng.normal(size=(200, 5)), 1)]
    plateau = np.zeros((9, 2))
    plateau[3:6, 0], plateau[8, 1], plateau[0, 1] = 1.0, 1.0, 0.999
    cases.append(plateau)
    with_nan = rng.normal(size=(50, 3))
    with_nan[10, 1] = np.nan
    cases.append(with_nan)
    for flat in cases:
        for margin in (0.0, 0.01, 0.5, 3.0):
            want = stress._candidate_samples_numpy(flat, margin)
            got = stress._candidate_samples(flat, margin)
            assert np.array_equal(got, want), (flat.shape, margin)
    assert list(stress._candidate_samples(plateau, 0.01)) == [0, 5, 8]
    assert stress._candidate_samples(np.full((4, 2), np.nan), 0.01).size == 0


@pytest.mark.parametrize("layout", ["lumped", "beams N = 16"])
def test_the_refinement_reads_joint_moments_only_where_a_peak_needs_them(layout, monkeypatch):
    """A refinement stage evaluates each measure's joint moments only at the points of the peaks
    that read them (not a string's or a rod's, not the other measure's): the report is the same,
    to the bit, as with every moment evaluated at every point, in both measures."""
    from tensegrity_mj.analytic.solver import simulate
    from tensegrity_mj.frames import parse_attitude
    from tensegrity_mj.scenario import drop_scenario

    spec = load_spec("experimental_vehicle")
    if layout != "lumped":
        spec = spec.with_rod_segments(16)
    net = build_network(spec)
    traj = simulate(net, drop_scenario(spec, height_m=3.25, attitude=parse_attitude("roll=30")))
    monkeypatch.setattr(stress, "_refined_peaks", stress._refined_peaks_reference)  # _loads_in's
    loads_in = stress._loads_in
    asked = []

    def every_moment(traj, t, measures, moment_rows=None):
        asked.append(moment_rows)
        return loads_in(traj, t, measures, None)

    reports = {m: stress.analyze(traj, measure=m).to_dict() for m in stress.STRESS_MEASURES}
    monkeypatch.setattr(stress, "_loads_in", every_moment)
    for m, want in reports.items():
        got = stress.analyze(traj, measure=m).to_dict()
        got["solve_time_s"] = want["solve_time_s"]
        assert got == want, m
    rows = [r for r in asked if r is not None]
    assert rows and all(0 < r["elastic"].sum() < len(r["elastic"]) for r in rows)


@pytest.mark.parametrize("name", list(NETS))
def test_the_trajectorys_joint_moments_are_the_joint_kernels_to_the_bit(name):
    """``forces.joint_moment_magnitudes`` (the moments without the end forces, what
    ``Trajectory.from_states`` stores) is ``forces.joint_moments``' magnitude exactly, over a
    history and for one state, and the joint angles the trajectory keeps from the same kernel are
    ``forces.joint_angles``' exactly."""
    from tensegrity_mj.forces import joint_moment_magnitudes
    from tensegrity_mj.trajectory import Trajectory

    net = NETS[name]
    x, v = _states(net, spread=2e-2)
    want = forces.joint_moments(net, x, v)[0]
    assert want.shape == (len(x), len(net.joints)) and np.all(want > 0)
    assert np.array_equal(joint_moment_magnitudes(net, x, v), want)
    assert np.array_equal(joint_moment_magnitudes(net, x[3], v[3]), want[3])
    traj = Trajectory.from_states(net, np.arange(len(x)), x, v, 0 * x, scenario=None, backend="")
    assert np.array_equal(traj.joint_moment, want)
    assert np.array_equal(traj.joint_angles, forces.joint_angles(net, x))  # kept, to the bit


def _refinement_cases():
    """Trajectories with dense output that exercise every branch of the compiled refinement:
    lumped Table I wall cases (tensegrity with its propeller clearance, prop guard with angled
    joints), a beam layout (N = 16), and a string law with the cable damping law."""
    from tensegrity_mj.analytic.solver import simulate
    from tensegrity_mj.frames import parse_attitude
    from tensegrity_mj.scenario import drop_scenario, wall_scenario

    table1, exp = load_spec("table1"), load_spec("experimental_vehicle").with_rod_segments(16)
    law = load_spec("reference_wall").with_string_law("catalog")
    wall = wall_scenario(table1, speed_mps=5.0, attitude=parse_attitude("yaw=30,roll=20"))
    return {
        "tensegrity": simulate(NETS["tensegrity"], wall, kernel="numba"),
        "prop guard": simulate(NETS["prop guard"], wall, kernel="numba"),
        "beams N = 16": simulate(
            NETS["beams N = 16"],
            drop_scenario(exp, height_m=7.0, attitude=parse_attitude("roll=30")),
            kernel="numba",
        ),
        "string law, cable damping": simulate(
            NETS["string law, cable damping"],
            wall_scenario(law, speed_mps=9.0, attitude=parse_attitude("yaw=-90,roll=45")),
            kernel="numba",
        ),
    }


REFINEMENT_CASES = {}


@pytest.mark.parametrize("name", list(NETS))
def test_the_compiled_refinement_is_the_reference_to_the_bit(name, monkeypatch):
    """The refinement as one compiled call (``stress._refine_all``: every stage's grid and dense
    states, and ``stress._refine_stage``: the axial forces and joint moments each peak reads,
    stresses, best points, next windows) finds the same peaks, times and members as the
    reference (``stress._refined_peaks_reference``: Python over the shared force kernels), to
    the bit, in both measures; so does the stage-by-stage loop a dense output without the
    compiled pieces takes; the single call is the path the analysis takes, and it raises peaks
    above the samples (so the comparison is not of unrefined samples)."""
    if not REFINEMENT_CASES:
        REFINEMENT_CASES.update(_refinement_cases())
    traj = REFINEMENT_CASES[name]
    calls, stages = [], []
    whole, stage = stress._refine_all, stress._refine_stage

    def counted(*args):
        calls.append(args[6].size)
        return whole(*args)

    def counted_stage(*args):
        stages.append(args[2].size)
        return stage(*args)

    monkeypatch.setattr(stress, "_refine_all", counted)
    monkeypatch.setattr(stress, "_refine_stage", counted_stage)
    compiled = {m: stress.analyze(traj, measure=m) for m in stress.STRESS_MEASURES}
    assert len(calls) == 2 and min(calls) > 0 and not stages
    plain = dataclasses.replace(traj, dense=lambda t: traj.dense(t))  # no pieces: stage by stage
    looped = {m: stress.analyze(plain, measure=m) for m in stress.STRESS_MEASURES}
    assert len(calls) == 2 and len(stages) == 2 * stress.REFINE_STAGES and min(stages) > 0
    monkeypatch.setattr(stress, "_refined_peaks", stress._refined_peaks_reference)
    for m, rep in compiled.items():
        got, want = rep.to_dict(), stress.analyze(traj, measure=m).to_dict()
        got["solve_time_s"] = want["solve_time_s"]
        assert got == want, m
        other = looped[m].to_dict()
        other["solve_time_s"] = want["solve_time_s"]
        assert other == want, m
    raised = [
        (m, key)
        for m, rep in compiled.items()
        for key in ("string", "rod", "bending", "node")
        if getattr(stress.stress_history(traj, m), key).size
        and rep.peaks[f"{key}_stress_Pa"] > getattr(stress.stress_history(traj, m), key).max()
    ]
    assert len(raised) >= 3, raised
    if name == "string law, cable damping":
        assert traj.network.string_law is not None and ("total", "string") in raised


@pytest.mark.parametrize("name", list(NETS))
def test_the_trajectorys_member_loads_are_member_forces_to_the_bit(name):
    """``forces.member_loads`` (what ``Trajectory.from_states`` stores: no unit vectors, the
    lengths kept for the analysis) gives ``forces.member_forces``' elastic and damper forces and
    ``forces.member_lengths`` exactly, with a string law over the samples' history and the cable
    damping law; the broken strings from those lengths are ``forces.broken_strings``'."""
    from tensegrity_mj.forces import member_loads, strings_broken

    net = NETS[name]
    x, v = _states(net, spread=2e-2 if net.string_law is not None else 3e-3)
    elastic, damping, length = member_loads(net, x, v)
    want = forces.member_forces(net, x, v)
    assert np.array_equal(elastic, want[0]) and np.array_equal(damping, want[1])
    assert np.array_equal(length, forces.member_lengths(net, x))
    t = np.linspace(0.0, 1e-2, len(x))
    assert strings_broken(net, t, length) == forces.broken_strings(net, t, x)
    if net.string_law is not None:
        assert forces.broken_strings(net, t, x)  # the spread breaks some strings
    law = forces.member_loads_and_law(net, x, v)[3]
    if net.string_law is None:
        assert law is None
    else:  # the strain and history the forces were computed over, as the analysis reads them
        eps = forces.string_strain(net, length)
        eps_max, broken = forces.law_history(net, eps)
        assert np.array_equal(law[0], eps) and np.array_equal(law[1], eps_max)
        assert np.array_equal(law[2], broken) and law[2].any()
        assert forces.strings_broken_at(net, t, law[0]) == forces.broken_strings(net, t, x)


def test_a_trajectorys_derived_values_follow_its_states():
    """``Trajectory.derived`` keeps a value per trajectory, and a copy with other states (which
    shares the cache dict) computes its own: the member lengths of the copy are the copy's."""
    import dataclasses as dc

    from tensegrity_mj.trajectory import Trajectory

    net = NETS["tensegrity"]
    x, v = _states(net, samples=5)
    traj = Trajectory.from_states(
        net, np.arange(5.0), x, v, np.zeros_like(x), scenario=None, backend="analytic"
    )
    assert np.array_equal(traj.member_lengths, forces.member_lengths(net, x))
    moved = dc.replace(traj, x=x * 1.01)
    assert moved.cache is traj.cache
    assert np.array_equal(moved.member_lengths, forces.member_lengths(net, x * 1.01))
    assert np.array_equal(traj.member_lengths, forces.member_lengths(net, x))


@pytest.mark.parametrize("name", list(NETS))
def test_one_series_of_the_stresses_is_the_numpy_stresses_to_the_bit(name):
    """``stress._series_kernel`` (the one series a refinement peak reads) is that series of
    ``stress.stress_from_loads_numpy`` exactly, for each of the five."""
    net = NETS[name]
    x, v = _states(net, spread=2e-2)
    tension = forces.member_forces(net, x, v)[0]
    moment = forces.joint_moments(net, x, v)[0]
    want = stress.stress_from_loads_numpy(net, tension, moment)
    consts = stress._refine_constants(net)[2]
    for kind, series in enumerate(want):
        got = stress._series_kernel(kind, tension, moment, *consts)
        assert got.shape == series.shape and np.array_equal(got, series), kind


def test_a_peaks_sample_and_windows_are_numpys():
    """``stress._sample_peak`` finds ``np.argmax``'s first maximum of the signed series, its row,
    and the windows of ``_candidate_samples_numpy``'s candidates, on series with ties, plateaus
    and a minimum (sign -1); a NaN gives NaN (the caller then takes numpy's path)."""
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.5, 1.5, 60))
    series = np.round(rng.normal(size=(60, 5)), 1)  # rounded: ties and plateaus
    for sign in (1.0, -1.0):
        flat = sign * series
        k, col = np.unravel_index(int(np.argmax(flat)), flat.shape)
        value, k_top, row, lo, hi = stress._sample_peak(series, sign, 0.3, 2, t)
        ks = stress._candidate_samples_numpy(flat, 0.3)
        assert (value, k_top) == (flat[k, col], k) and np.array_equal(row, flat[k])
        assert len(ks) > 3
        assert np.array_equal(lo, t[np.maximum(ks - 2, 0)])
        assert np.array_equal(hi, t[np.minimum(ks + 2, len(t) - 1)])
    series[7, 2] = np.nan
    assert np.isnan(stress._sample_peak(series, 1.0, 0.3, 2, t)[0])


def test_the_dense_states_without_the_velocities_are_the_dense_outputs():
    """``Trajectory.states_at`` and ``positions_at`` (the velocities only where asked) read the
    compiled run's dense-output pieces (``trajectory.dense_pieces``; the analysis' refinement
    and the dynamic buckling scan use them) and give ``traj.dense``'s numbers to the bit; a
    SciPy run (no pieces) goes through ``traj.dense`` with the same result; so do the rods'
    forces there (``Trajectory.rod_forces_at``) and the full rods' loads (``checks.rod_loads_at``,
    the dynamic buckling scan's)."""
    from tensegrity_mj import checks
    from tensegrity_mj.analytic.solver import simulate
    from tensegrity_mj.scenario import wall_scenario
    from tensegrity_mj.trajectory import dense_pieces

    spec = load_spec("table1")
    for kernel in ("numba", "numpy"):
        traj = simulate(NETS["tensegrity"], wall_scenario(spec, speed_mps=5.0), kernel=kernel)
        assert (dense_pieces(traj) is not None) == (kernel == "numba")
        t = np.linspace(traj.t[0], traj.t[-1], 777)
        x, v = traj.dense(t)
        need = np.arange(len(t)) % 3 == 0
        got_x, got_v = traj.states_at(t, need)
        assert np.array_equal(got_x, x) and np.array_equal(traj.positions_at(t), x)
        assert np.array_equal(got_v[need], v[need]) and not got_v[~need].any()
        assert all(np.array_equal(a, b) for a, b in zip(traj.states_at(t), (x, v)))
        assert np.array_equal(traj.rod_forces_at(t), forces.rod_forces(traj.network, x))
        want = checks.rod_loads_of_forces(traj.network, forces.rod_forces(traj.network, x))
        assert np.array_equal(checks.rod_loads_at(traj, t), want)


def test_the_trajectorys_contact_forces_are_the_numpy_forms_to_the_bit():
    """``NodeModel.contact_forces`` (the compiled depth, max and sum after numpy's dot product)
    gives the numpy form's forces exactly, on a wall and the ground together, an oblique plane
    and a plane at an offset, with nodes on both sides of each; a plane at offset -0.0 takes the
    numpy form."""
    from tensegrity_mj.analytic.model import NodeModel
    from tensegrity_mj.scenario import HalfSpace, ground, wall

    net = NETS["beams N = 16"]
    x, _ = _states(net, samples=50, spread=5e-2)
    x = x - x.mean(axis=(0, 1))  # about half the nodes inside each plane through the centre
    n = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    sets = (
        [wall(1e5), ground(3e4)],
        [HalfSpace(tuple(n), 0.01, 2e5, "oblique")],
        [HalfSpace((0.0, 0.0, 1.0), -0.0, 1e5, "signed zero")],
    )
    for obstacles in sets:
        model = NodeModel(net, obstacles)
        want = model.contact_forces_numpy(x)
        got = model.contact_forces(x)
        assert np.array_equal(got, want) and np.count_nonzero(want) > 0.2 * want.size / 3
        view = np.concatenate([x, x], axis=-1)[..., :3]  # non-contiguous, as the solver's are
        assert np.array_equal(model.contact_forces(view), model.contact_forces_numpy(view))


@pytest.mark.parametrize("name", ["tensegrity", "beams N = 16"])
def test_the_rods_buckling_loads_are_the_numpy_forms_to_the_bit(name):
    """``checks.rod_loads_of_forces`` (the dynamic buckling scan's loads: each full rod's most
    compressed piece) gives the numpy form's loads exactly, from rod forces in tension and in
    compression, with pieces at exactly zero force; and the check's result from those loads is
    ``dynamic_buckling``'s on the stresses."""
    from tensegrity_mj import checks

    net = NETS[name]
    rng = np.random.default_rng(3)
    force = rng.normal(scale=50.0, size=(300, len(net.rods)))
    force[::7, ::3] = 0.0
    force[::11] = np.abs(force[::11])  # every piece in tension: no compression
    force[5] = 0.0
    area = net.area[net.rods]
    stress_ = -force / area
    groups = checks._buckling_constants(net)[0]
    clipped = np.maximum(stress_, 0.0) * area
    want = np.stack([clipped[:, g].max(axis=1) for g in groups], axis=1)
    got = checks.rod_loads_of_forces(net, force)
    assert np.array_equal(got, want) and (want > 0).any() and (want == 0).any()
    t = np.linspace(0.0, 5e-3, len(force))
    a, b = checks.dynamic_buckling(net, t, stress_), checks.dynamic_buckling_of_loads(net, t, got)
    assert np.array_equal(a["stress"], b["stress"])
    assert np.array_equal(a["time_above_euler_s"], b["time_above_euler_s"])


def test_the_touchdown_utilisation_is_computed_once_per_trajectory(monkeypatch):
    """``droplimits.preload_utilisation`` (a validation case asks it for every check) reads one
    touchdown utilisation per trajectory and measure: the values of the whole history's first
    row, for the checks that have them."""
    from tensegrity_mj.analytic.solver import simulate
    from tensegrity_mj.scenario import drop_scenario

    exp = load_spec("experimental_vehicle")
    net = build_network(exp)
    traj = simulate(net, drop_scenario(exp, height_m=3.0), kernel="numba")
    report = stress.analyze(traj)
    calls = []
    history = droplimits.utilisation_history

    def counted(*args, **kw):
        calls.append(kw.get("samples"))
        return history(*args, **kw)

    monkeypatch.setattr(droplimits, "utilisation_history", counted)
    full = {m: history(traj, m) for m in stress.STRESS_MEASURES}
    read = 0
    for m in stress.STRESS_MEASURES:
        for name, check in report.checks.items():
            got = droplimits.preload_utilisation(traj, name, check.member, m)
            column = droplimits._PRELOADED_CHECKS.get(name)
            if got is None or column is None:
                continue
            names = net.member_names if column == "member" else net.joint_names
            assert got == float(full[m][column][0, names.index(check.member)])
            read += 1
    assert len(calls) == 2 and read >= 4


def _strain_warnings_numpy(traj):
    """The numpy form of ``stress._strain_warnings``' strains: (largest, member, value)."""
    net = traj.network
    stretch = (traj.member_lengths - net.rest_length) / net.rest_length
    strain = np.where(net.is_string, np.maximum(stretch, 0.0), np.abs(stretch))
    if net.is_mount is not None:
        strain = np.where(net.is_mount, 0.0, strain)
    largest = float(strain.max())
    if net.string_law is not None:
        strain = np.where(net.is_string, 0.0, strain)
    k_s, m_s = np.unravel_index(int(np.argmax(strain)), strain.shape)
    return largest, int(m_s), float(strain[k_s, m_s])


def test_the_strain_warning_is_the_numpy_forms_to_the_bit():
    """``stress._strain_kernel`` (one pass over the member lengths) gives the numpy form's
    largest strain, member and value exactly: slack and stretched strings, rods in tension and
    compression, soft mounts left out, the strings left out under a string law, a warning past
    the model's strain limit; ties name the first member."""
    from tensegrity_mj.study.validation import MOUNTED_MASS_KG
    from tensegrity_mj.trajectory import Trajectory

    exp = load_spec("experimental_vehicle")
    quad = dataclasses.replace(
        exp.quadcopter, mount_stiffness_N_per_m=2e3, mounted_mass_kg=MOUNTED_MASS_KG
    )
    nets = [*NETS.values(), build_network(exp.replace(quadcopter=quad))]
    assert any(n.is_mount is not None for n in nets) and any(n.string_law for n in nets)
    values = []
    for spread in (1e-6, 5e-2):
        for net in nets:
            x, v = _states(net, samples=60, spread=spread)
            zeros = np.zeros((len(x), net.n_nodes, 3))
            traj = Trajectory.from_states(
                net, np.arange(len(x)) * 1e-4, x, v, zeros, scenario=None, backend="analytic"
            )
            largest, m_s, value = _strain_warnings_numpy(traj)
            got = stress._strain_warnings(traj)
            assert got[0] == largest and (got[1] != []) == (value > stress.MAX_MODEL_STRAIN)
            kernel = stress._strain_kernel(
                np.ascontiguousarray(traj.member_lengths),
                np.ascontiguousarray(np.broadcast_to(net.rest_length, net.n_members), float),
                net.is_string,
                np.zeros(net.n_members, bool) if net.is_mount is None else net.is_mount,
                net.string_law is not None,
            )
            assert kernel == (largest, m_s, value)
            values.append(value)
    assert min(values) < stress.MAX_MODEL_STRAIN < max(values)  # warned and not
    tie = np.ones((3, 4))  # every member at the same strain: the first is named
    assert stress._strain_kernel(tie * 2.0, np.ones(4), np.zeros(4, bool),
                                 np.zeros(4, bool), False) == (1.0, 0, 1.0)  # fmt: skip
