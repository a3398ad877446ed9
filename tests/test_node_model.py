"""The analytic node model (paper Sec. II-A): equilibrium, energy, momentum, symmetry, and the
vectorized right-hand side and Jacobian against a plain loop and finite differences."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tensegrity_mj.analytic.model import NodeModel
from tensegrity_mj.analytic.solver import simulate
from tensegrity_mj.errors import SimulationError
from tensegrity_mj.forces import BENDING_AXIS_BLEND_RAD, joint_moments
from tensegrity_mj.frames import attitude_matrix, parse_attitude
from tensegrity_mj.scenario import wall, wall_scenario


def undamped(net):
    return dataclasses.replace(net, damping=0 * net.damping, joint_damping=0 * net.joint_damping)


def integrate(model, x, v, t_end, rtol=1e-9, atol=1e-12):
    y0 = np.r_[x.ravel(), v.ravel()]
    sol = solve_ivp(model.rhs, (0, t_end), y0, method="Radau", jac=model.jac, rtol=rtol, atol=atol)
    n = model.n
    return sol.t, sol.y[: 3 * n].T.reshape(-1, n, 3), sol.y[3 * n :].T.reshape(-1, n, 3)


def loop_accelerations(net, x, v, obstacles=(), gravity=False):
    """Plain, obvious oracle of Eq. ODE: loops over members, joints and nodes."""
    f = np.zeros_like(x)
    for k, (i, j) in enumerate(net.members):
        d = x[j] - x[i]
        length = math.sqrt(d @ d)
        e = d / length
        stretch = length - net.rest_length[k]
        if net.is_string[k] and stretch < 0:
            spring = 0.0
        else:
            spring = net.stiffness[k] * stretch
        damper = net.damping[k] * ((v[j] - v[i]) @ e)
        f[i] += (spring + damper) * e
        f[j] -= (spring + damper) * e
    for q, (b, m, e_) in enumerate(net.joints):
        u, w = x[b] - x[m], x[e_] - x[m]
        du, dw = v[b] - v[m], v[e_] - v[m]
        lu, lw = np.linalg.norm(u), np.linalg.norm(w)
        phi = math.atan2(np.linalg.norm(np.cross(u, w)), u @ w)
        if abs(net.joint_rest_angle[q] - math.pi) < 1e-9:
            theta = math.pi - phi
            axis = np.cross(-u, w)
            axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 0 else np.zeros(3)
            rel = np.cross(w, dw) / lw**2 - np.cross(u, du) / lu**2
            if net.joint_damping_law == "relative_rotation":
                damp = rel
            else:
                w_axis = theta**2 / (theta**2 + BENDING_AXIS_BLEND_RAD**2)
                damp = w_axis * (rel @ axis) * axis + (1 - w_axis) * rel
            moment = net.joint_stiffness[q] * theta * axis + net.joint_damping[q] * damp
            # Eq. bending_force_j: forces at the rod ends perpendicular to the rods,
            # magnitude M / L.
            fb = np.cross(moment, u) / lu**2
            fe = np.cross(w, moment) / lw**2
        else:
            eu, ew = u / lu, w / lw
            gu = -(ew - math.cos(phi) * eu) / (lu * math.sin(phi))
            gw = -(eu - math.cos(phi) * ew) / (lw * math.sin(phi))
            moment = net.joint_stiffness[q] * (phi - net.joint_rest_angle[q]) + net.joint_damping[
                q
            ] * (gu @ du + gw @ dw)
            fb, fe = -moment * gu, -moment * gw
        f[b] += fb
        f[e_] += fe
        f[m] -= fb + fe
    for n in range(len(x)):
        for o in obstacles:
            depth = o.offset - x[n] @ np.array(o.normal)
            if depth > 0:
                f[n] += o.stiffness * depth * np.array(o.normal)
    a = f / net.mass[:, None]
    if gravity:
        a[:, 2] -= 9.81
    return a


def perturbed_state(net, seed, touch=True):
    rng = np.random.default_rng(seed)
    x = net.x0_body @ attitude_matrix(20, 30, 40).T + rng.normal(0, 2e-3, net.x0_body.shape)
    if touch:
        x[:, 0] -= x[:, 0].min() + 1e-3  # a few nodes inside the wall
    v = rng.normal(0, 1.0, x.shape)
    return x, v


@pytest.mark.parametrize("law", ["bending_axis", "relative_rotation"])
@pytest.mark.parametrize("which", ["ref_net", "guard_net"])
def test_vectorized_rhs_matches_loop_oracle(which, law, request):
    net = (
        request.getfixturevalue(which)
        .with_bending_stiffness_factor(3.0)
        .with_joint_damping_law(law)
    )
    model = NodeModel(net, (wall(4.7e7),), gravity=True)
    for seed in range(3):
        x, v = perturbed_state(net, seed)
        a = model.accelerations(x, v)
        ref = loop_accelerations(net, x, v, model.obstacles, gravity=True)
        assert np.allclose(a, ref, rtol=1e-10, atol=1e-8 * np.abs(ref).max())


@pytest.mark.parametrize(
    "which, string_law", [("ref_net", "paper"), ("ref_net", "cable"), ("guard_net", "paper")]
)
def test_analytic_jacobian_matches_finite_differences(which, string_law, request):
    """Members (both string damping laws), joints and obstacle against central differences."""
    net = dataclasses.replace(request.getfixturevalue(which), string_damping_law=string_law)
    model = NodeModel(net, (wall(4.7e7),))
    x, v = perturbed_state(net, 7)
    y = np.r_[x.ravel(), v.ravel()]
    jac = model.jac(0.0, y)
    fd = np.empty_like(jac)
    for k in range(len(y)):
        h = 1e-7
        yp, ym = y.copy(), y.copy()
        yp[k] += h
        ym[k] -= h
        fd[:, k] = (model.rhs(0, yp) - model.rhs(0, ym)) / (2 * h)
    assert np.abs(jac - fd).max() < 1e-6 * np.abs(fd).max()


def test_pretensioned_shell_stays_at_rest(ref_net):
    model = NodeModel(ref_net)
    t, x, v = integrate(
        model, ref_net.x0_body, np.zeros_like(ref_net.x0_body), 0.002, rtol=1e-6, atol=1e-9
    )
    assert np.abs(x - ref_net.x0_body).max() < 1e-10
    assert np.abs(v).max() < 1e-8


@pytest.mark.parametrize("which", ["ref_net", "guard_net"])
def test_energy_conserved_in_free_vibration_without_damping(which, request):
    net = undamped(request.getfixturevalue(which))
    model = NodeModel(net)
    x, v = perturbed_state(net, 3, touch=False)
    t, xs, vs = integrate(model, x, v * 0.3, 0.0005, rtol=1e-8, atol=1e-11)
    e = model.energy(xs, vs)
    assert np.abs(e - e[0]).max() < 1e-6 * e[0]


def test_energy_restored_after_elastic_wall_bounce(ref_net):
    net = undamped(ref_net)
    scen = wall_scenario(net.spec, 3.0, parse_attitude("yaw=-90,roll=45"))
    model = NodeModel(net, scen.obstacles())
    x, v = scen.initial_state(net)
    t, xs, vs = integrate(model, x, v, 0.0015, rtol=1e-7, atol=1e-10)
    e = model.energy(xs, vs)
    touching = np.abs(model.contact_forces(xs)).sum(axis=2) > 0  # (T, N)
    assert touching.any(), "the vehicle did hit the wall"
    left = touching[:-1] & ~touching[1:]
    assert left.any(), "at least one node bounced off the wall within the window"
    assert np.abs(e - e[0]).max() < 1e-5 * e[0]
    ke_com = (
        0.5
        * net.total_mass
        * (net.mass @ vs[-1] / net.total_mass)
        @ (net.mass @ vs[-1] / net.total_mass)
    )
    assert ke_com < e[0]  # energy moved into vibration and back, none was lost


def free_flight_momenta(net, seed=5, t_end=0.001):
    """Linear and angular momentum histories (T, 3) of a perturbed free flight, no obstacle."""
    x, v = perturbed_state(net, seed, touch=False)
    t, xs, vs = integrate(NodeModel(net), x, v, t_end, rtol=1e-8, atol=1e-11)
    return np.einsum("n,tnk->tk", net.mass, vs), np.einsum("n,tnk->tk", net.mass, np.cross(xs, vs))


def test_momentum_conserved_without_obstacle(ref_net):
    """The paper's joint law (moment about the bending axis) conserves
    linear and angular momentum."""
    p, lmom = free_flight_momenta(ref_net)
    assert np.abs(p - p[0]).max() < 1e-9 * np.abs(p[0]).max() + 1e-12
    # exact but for the blend into the ball-joint rate below 1e-4 rad (a 1e-5 share at these bends)
    assert np.abs(lmom - lmom[0]).max() < 1e-5 * np.abs(lmom[0]).max()


def test_symmetric_head_on_hit_gives_mirror_symmetric_forces(ref_net):
    # yaw 90: body +y heads into the wall; the body x -> -x mirror is then a symmetry of the hit.
    scen = wall_scenario(ref_net.spec, 5.0, attitude_matrix(90, 0, 0), duration_s=0.004)
    traj = simulate(ref_net, scen, rtol=1e-8, atol_m=1e-11)
    mirror = {
        0: 1,
        1: 0,
        2: 3,
        3: 2,
        4: 6,
        6: 4,
        5: 7,
        7: 5,
        8: 8,
        9: 9,
        10: 10,
        11: 11,
        12: 14,
        14: 12,
        13: 15,
        15: 13,
    }
    index = {tuple(sorted(m)): k for k, m in enumerate(ref_net.members)}
    perm = [index[tuple(sorted((mirror[i], mirror[j])))] for i, j in ref_net.members]
    tension = traj.member_tension
    scale = np.abs(tension).max()
    assert np.abs(tension - tension[:, perm]).max() < 1e-6 * scale
    # the hit is also non-trivial: the strings near the wall load well beyond pre-tension
    assert tension[:, ref_net.strings].max() > 1.2 * ref_net.spec.shell.pretension_N


def test_solver_stops_with_message_when_state_goes_nan(ref_net, monkeypatch):
    scen = wall_scenario(ref_net.spec, 5.0, duration_s=0.001)
    orig = NodeModel._accelerations

    def broken(self, xv):
        return orig(self, xv) * np.nan

    monkeypatch.setattr(NodeModel, "_accelerations", broken)
    with pytest.raises(SimulationError, match="tighten"):
        simulate(ref_net, scen)


def test_ball_joint_damping_law_conserves_linear_momentum_only(ref_net):
    """The "relative_rotation" law (what MuJoCo's damped ball joints do) damps a turning bending
    plane too; point masses cannot carry the twist part of that moment, so angular momentum
    drifts."""
    p, lmom = free_flight_momenta(ref_net.with_joint_damping_law("relative_rotation"))
    assert np.abs(p - p[0]).max() < 1e-9 * np.abs(p[0]).max() + 1e-12
    assert np.abs(lmom - lmom[0]).max() > 1e-3 * np.abs(lmom[0]).max()
    with pytest.raises(ValueError, match="joint_damping_law"):
        ref_net.with_joint_damping_law("viscous")


def test_straight_joint_damping_is_defined_at_zero_deflection(ref_net):
    """At the exactly straight start the bending axis is roundoff;
    the moment must not depend on it."""
    x = ref_net.x0_body.copy()
    v = np.zeros_like(x)
    v[13, 2] = 1.0  # quadcopter node 13 moving perpendicular to its rod
    clean = joint_moments(ref_net, x, v)[0]
    noisy = joint_moments(ref_net, x + np.random.default_rng(0).normal(0, 1e-15, x.shape), v)[0]
    assert np.allclose(clean, noisy, rtol=1e-6)
    ball = joint_moments(ref_net.with_joint_damping_law("relative_rotation"), x, v)[0]
    assert np.allclose(clean, ball, rtol=1e-6)  # theta_dot -> |omega_rel| as theta -> 0
    assert clean[0] > 0.1


def test_impulse_equals_momentum_change(ref_net):
    scen = wall_scenario(ref_net.spec, 5.0, parse_attitude("yaw=-90,roll=45"))
    traj = simulate(ref_net, scen, rtol=1e-7, atol_m=1e-10)
    force = traj.contact_force.sum(axis=1)[:, 0]  # wall force along x (N)
    trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy < 2.0 has only trapz
    impulse = trapezoid(force, traj.t)
    dp = ref_net.total_mass * (traj.com_velocity[-1, 0] - traj.com_velocity[0, 0])
    assert impulse == pytest.approx(dp, rel=2e-3)
    assert dp > ref_net.total_mass * 5.0  # it did bounce back


def test_reference_wall_case_peaks_are_pinned(ref_net):
    """The reference wall case (docs/stress.md) at its documented values, to 1 %, in both stress
    measures: elastic (the rod's curvature with its true E I: what the paper's released code reads,
    its 69.06 N / 642 N / 74.6 MPa) and total (the joint's whole simulated moment plus the member
    dampers, Eq. BendingStress read literally)."""
    from tensegrity_mj.stress import analyze

    rep = analyze(
        simulate(ref_net, wall_scenario(ref_net.spec, 5.0, parse_attitude("yaw=-90,roll=45")))
    )
    assert rep.info["stress_measure"] == "elastic"
    expect = {
        "string_force_N": REF_PEAKS[0],
        "rod_force_N": REF_PEAKS[1],
        "bending_stress_Pa": REF_PEAKS[2],
        "node_stress_Pa": REF_PEAKS[3],
        "min_prop_clearance_m": REF_PEAKS[4],
        "bending_stress_total_Pa": REF_PEAKS_TOTAL[0],
        "node_stress_total_Pa": REF_PEAKS_TOTAL[1],
    }
    for key, value in expect.items():
        assert rep.peaks[key] == pytest.approx(value, rel=0.01), key
    # the dashpot is most of the literal bending peak: the elastic part is about 13 % of it
    assert rep.peaks["bending_stress_elastic_Pa"] / rep.peaks[
        "bending_stress_total_Pa"
    ] == pytest.approx(0.129, abs=0.01)


REF_PEAKS = (
    69.07,
    648.0,
    7.469e07,
    8.138e07,
    0.002961,
)  # N, N, Pa, Pa, m (scripts/bench_wall.py), elastic
REF_PEAKS_TOTAL = (5.774e08, 6.454e08)  # Pa: bending, node in the total measure


@pytest.mark.parametrize("which", ["ref_net", "guard_net"])
def test_radau_schur_solve_matches_a_dense_solve(which, request):
    """The solver's Newton systems (a I - J, real and complex a, as Radau forms them) solved through
    the half-size Schur complement agree with a dense solve; a matrix without the [[0, I], [K, C]]
    structure is factorised whole."""
    from tensegrity_mj.analytic.solver import _Radau

    net = request.getfixturevalue(which)
    model = NodeModel(net, (wall(4.7e7),))
    x, v = perturbed_state(net, 3)
    y = np.r_[x.ravel(), v.ravel()]
    jac = model.jac(0.0, y)
    radau = _Radau(model.rhs, 0.0, y, 1.0, jac=model.jac)
    rng = np.random.default_rng(0)
    for h in (1e-7, 1e-5, 1e-3):
        for mu in (3.6378342527444957, 2.6810828736277521 + 3.0504301992474105j):
            a = (mu / h) * np.eye(len(y)) - jac
            b = rng.normal(size=len(y)) * (1 + 0j if isinstance(mu, complex) else 1.0)
            factors = radau.lu(a.copy())
            assert factors[0] == "schur"
            got = radau.solve_lu(factors, b.copy())
            ref = np.linalg.solve(a, b)
            assert np.abs(got - ref).max() < 1e-9 * np.abs(ref).max()
    dense = rng.normal(size=jac.shape) + 10 * np.eye(len(y))
    factors = radau.lu(dense.copy())
    assert factors[0] == "full"
    b = rng.normal(size=len(y))
    np.testing.assert_allclose(dense @ radau.solve_lu(factors, b.copy()), b, atol=1e-10)


def test_contact_lookahead_adds_the_obstacle_spring_of_approaching_nodes_only(ref_net):
    """The Jacobian's contact look-ahead counts a node that reaches the wall within the next step as
    touching (for Newton's matrix only); nodes moving away or out of reach are unchanged."""
    k_o = 4.7e7
    model = NodeModel(ref_net, (wall(k_o),))
    x = ref_net.x0_body.copy()
    x[:, 0] += 1e-3 - x[:, 0].min()  # every node 1 mm or more from the wall
    v = np.zeros_like(x)
    first = int(np.argmin(x[:, 0]))
    v[first, 0] = -5.0  # reaches the wall in 0.2 ms
    y = np.r_[x.ravel(), v.ravel()]
    base = model.jac(0.0, y)
    model.set_contact_lookahead(1e-4)  # not within reach yet
    np.testing.assert_array_equal(model.jac(0.0, y), base)
    model.set_contact_lookahead(3e-4)
    ahead = model.jac(0.0, y)
    diff = ahead - base
    n3 = 3 * ref_net.n_nodes
    row = n3 + 3 * first
    assert diff[row, 3 * first] == pytest.approx(-k_o / ref_net.mass[first])
    diff[row, 3 * first] = 0.0
    assert not diff.any()
    v[first, 0] = 5.0  # moving away: nothing added
    np.testing.assert_array_equal(
        model.jac(0.0, np.r_[x.ravel(), v.ravel()]),
        NodeModel(ref_net, (wall(k_o),)).jac(0.0, np.r_[x.ravel(), v.ravel()]),
    )
    np.testing.assert_array_equal(model.rhs(0.0, y), NodeModel(ref_net, (wall(k_o),)).rhs(0.0, y))


@pytest.mark.parametrize("which", ["ref_net", "guard_net"])
def test_stage_rhs_equals_single_evaluations_exactly(which, request):
    """Radau's three stages evaluated in one vectorized call give the single calls' numbers bit for
    bit (the batched Newton iteration must not change the method's steps)."""
    net = request.getfixturevalue(which)
    model = NodeModel(net, (wall(4.7e7),), gravity=True)
    ys = np.array(
        [np.r_[x.ravel(), v.ravel()] for x, v in (perturbed_state(net, s) for s in range(3))]
    )
    batched = model.rhs_stages(np.zeros(3), ys)
    for k in range(3):
        np.testing.assert_array_equal(batched[k], model.rhs(0.0, ys[k]))
    bad = ys.copy()
    bad[1, 0] = np.nan
    with pytest.raises(FloatingPointError, match="not finite"):
        model.rhs_stages(np.zeros(3), bad)


def test_batched_stage_newton_reproduces_scipy_iteration_exactly(ref_net, monkeypatch):
    """The node model's run with the stages batched takes the same steps to the same states as
    SciPy's own collocation solve (one stage per call), with the same evaluation count; a Radau run
    of another right-hand side in the same process still goes through SciPy's function."""
    import scipy.integrate._ivp.radau as scipy_radau

    from tensegrity_mj.analytic import solver

    scen = wall_scenario(ref_net.spec, 5.0, parse_attitude("yaw=-90,roll=45"))
    batched = simulate(ref_net, scen)
    if not batched.extras["stage_batching"]:
        pytest.skip(
            "this SciPy's solve_collocation_system is not a checked one: the node model runs "
            "unbatched"
        )
    assert hasattr(scipy_radau.solve_collocation_system, "scipy_collocation")
    assert batched.extras["blas_single_thread"]
    original = scipy_radau.solve_collocation_system.scipy_collocation
    calls = []

    def counting(*args):
        calls.append(1)
        return original(*args)

    monkeypatch.setattr(scipy_radau, "solve_collocation_system", counting)
    monkeypatch.setattr(solver, "_install_stage_collocation", lambda: False)
    single = simulate(ref_net, scen)
    assert calls, "the reference run must use SciPy's own collocation solve"
    np.testing.assert_array_equal(batched.t, single.t)
    np.testing.assert_array_equal(batched.x, single.x)
    np.testing.assert_array_equal(batched.v, single.v)
    assert batched.extras["rhs_evals"] == single.extras["rhs_evals"]
    monkeypatch.undo()

    def decay(t, y):  # a stiff linear test problem without ``stages``
        return np.array([-1e4 * (y[0] - np.cos(t)), -y[1]])

    assert scipy_radau.solve_collocation_system is not original  # the stage path is installed
    through_wrapper = solve_ivp(decay, (0, 1), [0.0, 1.0], method="Radau", rtol=1e-8, atol=1e-10)
    monkeypatch.setattr(scipy_radau, "solve_collocation_system", original)
    plain = solve_ivp(decay, (0, 1), [0.0, 1.0], method="Radau", rtol=1e-8, atol=1e-10)
    assert plain.success and plain.y[1, -1] == pytest.approx(math.exp(-1), rel=1e-6)
    np.testing.assert_array_equal(through_wrapper.t, plain.t)
    np.testing.assert_array_equal(through_wrapper.y, plain.y)
    assert through_wrapper.nfev == plain.nfev


def test_node_model_numbers_do_not_depend_on_the_callers_blas_threads(ref_net):
    """Threaded and serial OpenBLAS round the LU differently and Radau's steps follow the roundoff,
    so the solver pins BLAS/LAPACK to one thread: a caller on two threads gets the same trajectory
    as one on one thread, and keeps its own setting afterwards."""
    from threadpoolctl import ThreadpoolController, threadpool_limits

    scen = wall_scenario(ref_net.spec, 5.0, parse_attitude("yaw=-90,roll=45"))
    runs = []
    for threads in (2, 1):
        with threadpool_limits(limits=threads, user_api="blas"):
            runs.append(simulate(ref_net, scen))
            assert all(
                c.num_threads == threads
                for c in ThreadpoolController().select(user_api="blas").lib_controllers
            )
    np.testing.assert_array_equal(runs[0].t, runs[1].t)
    np.testing.assert_array_equal(runs[0].x, runs[1].x)


def test_unknown_scipy_collocation_body_is_left_alone(ref_net, monkeypatch):
    """A SciPy whose collocation function has the same signature but other code is not replaced:
    the node model then runs on it, unbatched, and still solves the case."""
    import scipy.integrate._ivp.radau as scipy_radau

    from tensegrity_mj.analytic import solver

    installed = scipy_radau.solve_collocation_system
    original = getattr(installed, "scipy_collocation", installed)
    calls = []

    def solve_collocation_system(fun, t, y, h, Z0, scale, tol, LU_real, LU_complex, solve_lu):
        calls.append(1)  # not SciPy's code: its fingerprint is unknown
        return original(fun, t, y, h, Z0, scale, tol, LU_real, LU_complex, solve_lu)

    assert solver._code_fingerprint(original) in solver._KNOWN_COLLOCATION
    assert solver._code_fingerprint(solve_collocation_system) not in solver._KNOWN_COLLOCATION
    monkeypatch.setattr(scipy_radau, "solve_collocation_system", solve_collocation_system)
    traj = simulate(ref_net, wall_scenario(ref_net.spec, 5.0, parse_attitude("yaw=-90,roll=45")))
    assert calls and traj.extras["stage_batching"] is False
    assert scipy_radau.solve_collocation_system is solve_collocation_system
    assert traj.status == "rebound"


def test_node_model_runs_in_threads_match_the_serial_run(ref_net):
    """Runs in several threads of one process take turns with the process-wide BLAS setting (one
    lock), so each gives the serial run's trajectory."""
    from concurrent.futures import ThreadPoolExecutor

    scen = wall_scenario(ref_net.spec, 5.0, parse_attitude("yaw=-90,roll=45"))
    serial = simulate(ref_net, scen)
    with ThreadPoolExecutor(3) as pool:
        runs = list(pool.map(lambda _: simulate(ref_net, scen), range(3)))
    for run in runs:
        np.testing.assert_array_equal(run.x, serial.x)
        assert run.extras["blas_single_thread"]


def test_full_duration_holds_the_free_vibration_peak_the_rebound_stop_cuts():
    """``AnalyticOptions.terminate = False`` runs the whole duration on both kernels. In Table I
    direction 40 (factor 16) the rebound stop ends the run at 13 ms with a 15.5 MPa peak at
    impact; run on, the peak is 31.3 MPa at 17.4 ms, in the free vibration after separation
    (docs/stress.md, "The rebound stop decides part of the tensegrity's peaks"). The two kernels
    agree on it to the default tolerance's peak accuracy (0.1 %)."""
    from tensegrity_mj.backends import get_backend, make_options
    from tensegrity_mj.spec import load_spec
    from tensegrity_mj.stress import analyze
    from tensegrity_mj.study.montecarlo import StudyConfig, case_scenario, study_network

    config = StudyConfig(load_spec("table1").with_bending(bending_stiffness_factor=16))
    net = study_network(config, "tensegrity")
    scenario = case_scenario(config, config.direction(40), "tensegrity")
    backend = get_backend("analytic")
    stopped = backend.simulate(net, scenario, make_options("analytic"))
    assert stopped.status == "rebound" and stopped.t[-1] < 0.5 * scenario.duration_s
    peak_stopped = analyze(stopped).max_stress_Pa
    peaks = []
    for kernel in ("numba", "numpy"):
        options = make_options("analytic", kernel=kernel, terminate=False)
        traj = backend.simulate(net, scenario, options)
        assert traj.status == "duration" and traj.t[-1] == scenario.duration_s
        report = analyze(traj)
        assert report.peak_times_s["node"] > stopped.t[-1]
        peaks.append(report.max_stress_Pa)
    assert peaks[0] > 1.8 * peak_stopped
    assert peaks[1] == pytest.approx(peaks[0], rel=1e-3)


def test_terminate_must_be_a_flag():
    from tensegrity_mj.backends import make_options

    for backend in ("analytic", "mujoco"):
        with pytest.raises(ValueError, match="terminate = 'no' must be True or False"):
            make_options(backend, terminate="no")
