"""String material laws as data (``[<material>.law]``, ``shell.string_law = "catalog"``).

A single string between a fixed and a moving node, undamped, on both node-model kernels: pulled
it follows the tabulated curve, unloaded it keeps the permanent set and the energy of the
tabulated loop is gone, pulled past its break strain it carries nothing and the run says which
string broke and when. MuJoCo (force actuators on the tendons) against the node model on the
reference wall case; the compiled kernels' forces and Jacobian against the numpy model's with the
history on every branch; a malformed law is a one-line error naming the entry and the field.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from tensegrity_mj.analytic import kernels
from tensegrity_mj.analytic.model import NodeModel
from tensegrity_mj.analytic.solver import simulate
from tensegrity_mj.errors import SpecError
from tensegrity_mj.forces import LawTension, law_backbone, law_stress
from tensegrity_mj.frames import parse_attitude
from tensegrity_mj.network import build_network
from tensegrity_mj.scenario import wall, wall_scenario
from tensegrity_mj.spec import MATERIALS_FILE, _read_toml, load_materials, load_spec
from tensegrity_mj.stress import analyze
from tensegrity_mj.study.crosscheck import run_cases

KERNELS = ("numpy", "numba")
FAR_NODE_KG = 1e3
"""The fixed end: a node 2e4 times the moving one's mass (the reduced mass is then the moving
node's to 5e-5, which the energy balances below take into account exactly)."""
MOVING_KG = 0.05


@pytest.fixture(scope="module")
def law_spec():
    return load_spec("reference_wall").with_string_law("catalog")


@pytest.fixture(scope="module")
def law_net(law_spec):
    return build_network(law_spec)


def one_string(net):
    """String 0 of ``net`` alone: node 0 heavy (the clamp), node 1 moving, no damper, no joints."""
    m = int(net.strings[0])
    a, b = (int(v) for v in net.members[m])
    pick = lambda arr: np.asarray(arr)[[m]]  # noqa: E731
    x0 = net.x0_body[[a, b]]
    return dataclasses.replace(
        net,
        x0_body=x0,
        mass=np.array([FAR_NODE_KG, MOVING_KG]),
        members=np.array([[0, 1]]),
        is_string=np.array([True]),
        rest_length=pick(net.rest_length),
        stiffness=pick(net.stiffness),
        damping=np.zeros(1),
        area=pick(net.area),
        youngs_modulus=pick(net.youngs_modulus),
        second_moment=np.zeros(1),
        outer_radius=pick(net.outer_radius),
        rod_id=np.array([-1]),
        member_names=(net.member_names[m],),
        prestress_tension=pick(net.prestress_tension),
        joints=np.zeros((0, 3), int),
        joint_rest_angle=np.zeros(0),
        joint_stiffness=np.zeros(0),
        joint_damping=np.zeros(0),
        joint_radius=np.zeros(0),
        joint_second_moment=np.zeros(0),
        joint_names=(),
        face_nodes=None,
        is_mount=None,
        mounts=None,
    )


def pull(net, speed, duration=0.03):
    """The moving node starts at the string's rest length moving away along it at ``speed``."""
    e = net.x0_body[1] - net.x0_body[0]
    e = e / np.linalg.norm(e)
    x0 = np.array([np.zeros(3), e * net.rest_length[0]])
    v0 = np.array([np.zeros(3), e * speed])
    up = np.cross(e, [1.0, 0.0, 0.0] if abs(e[0]) < 0.9 else [0.0, 1.0, 0.0])
    return SimpleNamespace(  # a scenario with no obstacle whose events never fire
        kind="pull",
        speed_mps=speed,
        gravity=False,
        duration_s=duration,
        normal=up / np.linalg.norm(up),
        rebound_speed_mps=1e9,
        obstacles=lambda: (),
        initial_state=lambda _net: (x0, v0),
    ), e


def work_to(law, eps):
    """The tabulated curve's area up to eps (J/m^3), by the trapezoid rule on its own points."""
    e, s = np.asarray(law.strain), np.asarray(law.stress_Pa)
    sig = np.interp(eps, e, s)
    inside = e < eps
    pts_e, pts_s = np.r_[e[inside], eps], np.r_[s[inside], sig]
    return float(np.sum(0.5 * (pts_s[1:] + pts_s[:-1]) * np.diff(pts_e)))


def reduced(m):
    return m * FAR_NODE_KG / (m + FAR_NODE_KG)


@pytest.mark.parametrize("kernel", KERNELS)
def test_a_quasi_static_pull_follows_the_tabulated_curve(law_net, kernel):
    """While the string lengthens its tension is A sigma(eps) of the table (1e-9), and the strain
    where the node stops is the one whose tabulated work equals the kinetic energy (1 %)."""
    net = one_string(law_net)
    law = net.string_law
    speed = 6.5
    traj = simulate(net, pull(net, speed)[0], kernel=kernel)
    eps = (net.member_lengths(traj.x)[:, 0] - net.rest_length[0]) / net.rest_length[0]
    k_top = int(np.argmax(eps))
    load = slice(1, k_top + 1)
    table = net.area[0] * np.interp(eps[load], law.strain, law.stress_Pa)
    np.testing.assert_allclose(traj.member_tension[load, 0], table, rtol=1e-9)
    assert eps[k_top] > 0.1  # the pull covers half the curve
    tt = np.linspace(traj.t[k_top - 1], traj.t[k_top + 1], 2001)
    xd, _ = traj.dense(tt)
    top = float(((net.member_lengths(xd)[:, 0] - net.rest_length[0]) / net.rest_length[0]).max())
    energy = 0.5 * reduced(MOVING_KG) * speed**2
    volume = net.area[0] * net.rest_length[0]
    expect = _strain_for_work(law, energy / volume)
    assert top == pytest.approx(expect, rel=0.01)


def _strain_for_work(law, w):
    lo, hi = 0.0, law.break_strain
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if work_to(law, mid) < w else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("kernel", KERNELS)
def test_a_load_unload_cycle_dissipates_the_tabulated_loop(law_net, kernel):
    """Loaded to eps_max and let go, the string unloads along the line to its permanent set
    set_fraction x eps_max and goes slack: the kinetic energy lost is the tabulated loop's area
    A L0 (W(eps_max) - sigma(eps_max) (1 - s) eps_max / 2) to 2 %, and the slack length is the
    set's."""
    net = one_string(law_net)
    law = net.string_law
    speed = 6.5
    sc, e = pull(net, speed, duration=0.03)
    traj = simulate(net, sc, kernel=kernel)
    eps = (net.member_lengths(traj.x)[:, 0] - net.rest_length[0]) / net.rest_length[0]
    eps_max = float(eps.max())
    assert eps[-1] < law.set_fraction * eps_max  # it came back past its set: slack
    assert abs(traj.member_tension[-1, 0]) == 0.0
    v_rel = (traj.v[-1, 1] - traj.v[-1, 0]) @ e
    mu = reduced(MOVING_KG)
    lost = 0.5 * mu * (speed**2 - v_rel**2)
    volume = net.area[0] * net.rest_length[0]
    sig_top = float(law_backbone(law, np.array(eps_max))[0])
    loop = volume * (work_to(law, eps_max) - 0.5 * sig_top * (1 - law.set_fraction) * eps_max)
    assert lost == pytest.approx(loop, rel=0.02)
    assert lost > 0.3 * 0.5 * mu * speed**2  # nylon's loop is no small correction


@pytest.mark.parametrize("kernel", KERNELS)
def test_a_string_pulled_past_its_break_strain_carries_nothing(law_net, kernel):
    """At eps_b = 0.20 the string breaks: the solver's step lands on the break (the first sample
    past it within 1 % of eps_b, the tension never above the break stress by 1 %), no force
    afterwards (the node flies on at constant speed), and the run's record names the string and
    when it broke."""
    net = one_string(law_net)
    law = net.string_law
    volume = net.area[0] * net.rest_length[0]
    speed = 1.2 * math.sqrt(2 * volume * work_to(law, law.break_strain) / reduced(MOVING_KG))
    sc, e = pull(net, speed, duration=0.02)
    traj = simulate(net, sc, kernel=kernel)
    broken = traj.extras["strings_broken"]
    assert [b["string"] for b in broken] == [net.member_names[0]]
    t_break = broken[0]["t_s"]
    assert law.break_strain <= broken[0]["strain"] < 1.01 * law.break_strain  # the step found it
    assert traj.member_tension[:, 0].max() < 1.01 * net.area[0] * law.break_stress_Pa
    after = traj.t > t_break
    assert after.sum() > 3
    assert np.all(traj.member_tension[after, 0] == 0.0)
    v_rel = (traj.v[after, 1] - traj.v[after, 0]) @ e
    np.testing.assert_allclose(v_rel, v_rel[0], rtol=1e-9)  # no force: constant speed
    k = int(np.argmax(traj.t >= t_break))
    eps_before = (
        net.member_lengths(traj.x[k - 1 : k])[0, 0] - net.rest_length[0]
    ) / net.rest_length[0]
    assert eps_before < law.break_strain <= broken[0]["strain"]


def _on_every_branch(law_net, variant: str, kink_every: int = 0):
    """The reference network without joints on ``variant``'s law, a state with its strings on
    the loading curve, the unloading line, below the set and broken (different strings), and
    with ``kink_every`` > 0 every such string's history at its own strain (the kink): (network,
    NodeModel, kernel parameters, state y, the strings' strains)."""
    law = law_net.string_law
    if variant == "nylon, set 0":
        law = dataclasses.replace(law, set_fraction=0.0)
    elif variant.startswith("uhmwpe"):
        law = load_materials()["uhmwpe_dyneema"].law
    net = dataclasses.replace(law_net, string_law=law, joints=np.zeros((0, 3), int),
                              joint_rest_angle=np.zeros(0),
                              joint_stiffness=np.zeros(0), joint_damping=np.zeros(0),
                              joint_radius=np.zeros(0), joint_second_moment=np.zeros(0),
                              joint_names=())  # fmt: skip
    obstacles = (wall(4.7e7),)
    model = NodeModel(net, obstacles)
    params = kernels.kernel_params(net, obstacles)
    rng = np.random.default_rng(3)
    x = net.x0_body * 1.03 + 1e-3 * rng.standard_normal(net.x0_body.shape)
    x[:, 0] -= x[:, 0].min() - 1e-2  # clear of the wall
    v = rng.standard_normal(x.shape)
    y = np.r_[x.ravel(), v.ravel()]
    eps = (net.member_lengths(x)[net.strings] - net.rest_length[net.strings]) / net.rest_length[
        net.strings
    ]
    s = net.string_law.set_fraction
    eps_max = eps * 0.8  # loading curve (eps above eps_max; not at the kink eps = eps_max)
    eps_max[1::4] = eps[1::4] * 1.3  # unloading line (set below eps)
    if s > 0:
        eps_max[2::4] = eps[2::4] / (0.8 * s)  # below the set: slack
    if kink_every:
        eps_max[::kink_every] = eps[::kink_every]
    broken = np.zeros(len(eps), bool)
    broken[3] = True
    model.law_state = (eps_max, broken)
    params[25][net.strings] = eps_max
    params[26][net.strings] = broken
    return net, model, params, y, eps


@pytest.mark.parametrize("variant", ["nylon", "nylon, set 0", "uhmwpe (elastic)"])
def test_stages_on_lanes_equal_three_right_hand_sides_on_every_branch(law_net, variant):
    """The three Radau stages' right-hand sides on vector lanes (``kernels.rhs_stages``, the
    law's branches per stage as selects) are three ``rhs`` calls' numbers bit for bit, on every
    branch of the law, with stage offsets that put some strings' three stages on both sides of
    their history's kink (loading in one stage, unloading in another)."""
    net, _, params, y, eps = _on_every_branch(law_net, variant, kink_every=5)
    rng = np.random.default_rng(4)
    z = 1e-5 * rng.standard_normal((3, y.size))
    out, scratch = np.empty((3, y.size)), kernels.stage_scratch(y.size)
    totals = kernels.rhs_stages(params[28], y, z, scratch, out)
    sides = set()
    for i in range(3):
        one = np.empty_like(y)
        assert kernels.rhs(params, y + z[i], one) == totals[i]
        assert np.array_equal(one, out[i])
        x = (y + z[i])[: 3 * net.n_nodes].reshape(-1, 3)
        strain = (net.member_lengths(x[None])[0] - net.rest_length)[net.strings]
        sides.add(tuple(strain[::5] / net.rest_length[net.strings][::5] > eps[::5]))
    assert len(sides) > 1  # the stages do fall on different branches


@pytest.mark.parametrize("variant", ["nylon", "nylon, set 0", "uhmwpe (elastic)"])
def test_compiled_forces_and_jacobian_equal_the_numpy_model_on_every_branch(law_net, variant):
    """With the history put on the loading curve, on the unloading line, below the set and broken
    (different strings), the compiled accelerations equal NodeModel's to roundoff and both
    Jacobians equal central differences of the accelerations (the law's analytic derivative);
    for nylon's law, a linear-set law whose set is 0 and an elastic one."""
    net, model, params, y, _ = _on_every_branch(law_net, variant)
    n3 = 3 * net.n_nodes
    dy = np.empty_like(y)
    kernels.rhs(params, y, dy)
    ref = model.rhs(0.0, y)
    np.testing.assert_allclose(dy, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    jac = model.jac(0.0, y)
    kk, cc = np.empty((n3, n3)), np.empty((n3, n3))
    kernels.jacobian_blocks(params, y, 0.0, kk, cc)
    np.testing.assert_allclose(kk, jac[n3:, :n3], rtol=0, atol=1e-9 * np.abs(jac).max())
    np.testing.assert_allclose(cc, jac[n3:, n3:], rtol=0, atol=1e-9 * np.abs(jac).max())
    h = 1e-8
    fd = np.empty((n3, n3))
    for c in range(n3):
        yp, ym = y.copy(), y.copy()
        yp[c] += h
        ym[c] -= h
        fd[:, c] = (model.rhs(0.0, yp)[n3:] - model.rhs(0.0, ym)[n3:]) / (2 * h)
    np.testing.assert_allclose(jac[n3:, :n3], fd, rtol=0, atol=1e-5 * np.abs(fd).max())


def test_mujoco_agrees_with_the_node_model_on_the_reference_wall_case(law_net):
    """The reference wall case (5 m/s, yaw -90, roll 45) with braided nylon's tabulated law:
    every peak of the cross-check within 5 % except the elastic bending peak, which differs as it
    does under the linear law (MuJoCo's ball joints damp the whole relative rotation,
    test_crosscheck.py); no string breaks."""
    row = run_cases(law_net, [wall_scenario(law_net.spec, 5.0, parse_attitude("yaw=-90,roll=45"))])[
        0
    ]
    d = row["rel_diff"]
    for q in (
        "string_stress_Pa",
        "rod_stress_Pa",
        "bending_stress_total_Pa",
        "node_stress_total_Pa",
    ):
        assert abs(d[q]) < 0.05, f"{q}: MuJoCo differs by {d[q] * 100:+.2f} %"
    assert -0.09 < d["bending_stress_elastic_Pa"] < -0.03


def test_the_law_changes_the_reference_case_and_the_check_reads_the_laws_allowable(law_net):
    """Against Table I's linear 4.1 GPa, nylon's curve (tangent 1.59 GPa at pre-tension) softens
    the strings: the string peak drops; the string check divides by the law's allowable break
    stress and says so; the report lists no broken string."""
    rep = analyze(simulate(law_net, wall_scenario(law_net.spec), kernel="numba"))
    lin = build_network(load_spec("reference_wall"))
    rep_lin = analyze(simulate(lin, wall_scenario(lin.spec), kernel="numba"))
    assert rep.peaks["string_stress_Pa"] < 0.9 * rep_lin.peaks["string_stress_Pa"]
    check = rep.checks["string_strength"]
    assert check.allowable == law_net.string_law.allowable_break_stress_Pa
    assert "allowable break stress" in check.equation
    assert law_net.youngs_modulus[0] == pytest.approx(1.589e9, rel=1e-3)


def test_the_paper_specs_keep_the_linear_law():
    for name in ("reference_wall", "table1", "experimental_vehicle"):
        spec = load_spec(name)
        assert spec.shell.string_law == "linear"
        assert build_network(spec).string_law is None


def _catalog_with(tmp_path, **law_changes):
    raw = _read_toml(MATERIALS_FILE)
    law = dict(raw["braided_nylon"]["law"])
    for k, v in law_changes.items():
        if v is None:
            law.pop(k, None)
        else:
            law[k] = v
    lines = []
    for name, entry in raw.items():
        lines.append(f"[{name}]")
        lines += [f"{k} = {_toml(v)}" for k, v in entry.items() if k != "law"]
        sub = law if name == "braided_nylon" else entry.get("law")
        if sub is not None:
            lines.append(f"[{name}.law]")
            lines += [f"{k} = {_toml(v)}" for k, v in sub.items()]
    path = tmp_path / "materials.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _toml(v):
    if isinstance(v, str):
        return '"' + v.replace('"', "'") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):  # the best-estimate subtables, written inline
        return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"
    return repr(v)


NYLON = load_materials()["braided_nylon"].law


@pytest.mark.parametrize(
    "change, words",
    [
        (dict(strain=[0.0, 0.05, 0.05, 0.2], stress_Pa=[0.0, 1e8, 2e8, 4e8]), "law.strain.2"),
        (dict(strain=[0.0, 0.1, 0.2], stress_Pa=[0.0, -1e6, 4e8]), "braided_nylon.law.stress_Pa.1"),
        (dict(break_strain=0.15), "braided_nylon.law.break_strain"),
        (
            dict(strain=[0.0, 10.0, 20.0], stress_Pa=[0.0, 2e8, 4e8], break_strain=1.0),
            "braided_nylon.law.strain.2",
        ),  # fmt: skip
        (
            dict(stress_Pa=[round(s / 1e6, 3) for s in NYLON.stress_Pa]),
            "braided_nylon.law.stress_Pa",
        ),
        (dict(unloading="plastic"), "braided_nylon.law.unloading"),
        (dict(stress_Pa=None), "braided_nylon.law"),
    ],
)
def test_a_malformed_law_is_a_one_line_error_naming_entry_and_field(tmp_path, change, words):
    path = _catalog_with(tmp_path, **change)
    with pytest.raises(SpecError) as err:
        load_materials(path)
    msg = str(err.value)
    assert "\n" not in msg and words in msg and str(path) in msg


def test_the_catalog_laws_load_and_a_spec_without_a_law_refuses_catalog():
    mats = load_materials()
    assert mats["braided_nylon"].law.unloading == "linear_set"
    assert mats["uhmwpe_dyneema"].law.break_strain == 0.035
    assert mats["carbon_fibre_tube"].law is None
    spec = load_spec("reference_wall")
    spec = spec.replace(
        shell=dataclasses.replace(spec.shell, string_material=mats["aluminium_6061_t6"])
    )
    with pytest.raises(SpecError, match="has no \\[aluminium_6061_t6.law\\]"):
        spec.with_string_law("catalog")
    with pytest.raises(SpecError, match="--string-law"):
        spec.with_string_law("tabulated", "--string-law")


@pytest.mark.parametrize("line", ["braided_nylon", "uhmwpe_dyneema"])
def test_mujocos_per_step_tension_is_the_law(line):
    """forces.LawTension (MuJoCo's per-step evaluation) equals forces.law_stress on every branch:
    slack, loading, past the curve's end, unloading line, below the set, broken."""
    law = load_materials()[line].law
    rng = np.random.default_rng(1)
    eps = rng.uniform(-0.05, 1.3 * law.break_strain, 4000)
    eps_max = np.maximum(eps + rng.uniform(-0.05, 0.1, eps.size), 0.0)
    broken = rng.uniform(size=eps.size) < 0.1
    expect = law_stress(law, eps, eps_max, broken)[0]
    np.testing.assert_allclose(LawTension(law)(eps, eps_max, broken), expect, rtol=1e-12, atol=1e-3)


def test_a_saved_run_reopens_on_its_law(law_net, tmp_path):
    """A trajectory saved from a catalog-law run reopens on the law (not Table I's spring): the
    same string tensions, recomputed from the saved states with the replayed history."""
    from tensegrity_mj.trajectory import load

    traj = simulate(law_net, wall_scenario(law_net.spec), kernel="numba")
    traj.save(tmp_path / "trajectory.npz")
    back = load(tmp_path / "trajectory.npz")
    assert back.network.string_law is not None
    np.testing.assert_allclose(back.member_tension, traj.member_tension, rtol=1e-12, atol=1e-9)


def test_a_sampled_break_stretches_the_whole_curve(law_spec):
    """StringLaw.with_break moves the break to a sampled strain and stress with the curve's shape
    kept (every point scaled), and a spec builds on it: a 30 % break strain at 390 MPa softens
    the line (its tangent at pre-tension falls by more than 30 %); an impossible break is refused
    naming the law."""
    law = law_spec.shell.string_material.law
    new = law.with_break(0.30, 3.9e8)
    assert new.strain[-1] == pytest.approx(0.30) and new.stress_Pa[-1] == pytest.approx(3.9e8)
    np.testing.assert_allclose(
        np.asarray(new.stress_Pa) / 3.9e8, np.asarray(law.stress_Pa) / law.stress_Pa[-1]
    )
    net = build_network(law_spec.with_string_law("catalog", data=new))
    assert net.string_law is new
    assert net.youngs_modulus[0] < 0.7 * build_network(law_spec).youngs_modulus[0]
    with pytest.raises(SpecError, match="braided_nylon.law"):
        law.with_break(2.0)


def test_the_report_says_which_strings_broke_and_when(law_net):
    """The reference design at 40 m/s on the nylon law breaks strings on both backends: the report
    (JSON and text) lists each broken string with its time, its tension is 0 from the next sample
    on, and the two backends break the same string first."""
    from tensegrity_mj.sim.scenarios import simulate as mujoco_simulate

    sc = wall_scenario(law_net.spec, 40.0)
    first = []
    for traj in (simulate(law_net, sc, kernel="numba"), mujoco_simulate(law_net, sc)):
        rep = analyze(traj)
        broken = rep.to_dict()["strings_broken"]
        assert broken and broken == traj.extras["strings_broken"]
        for b in broken:
            m = law_net.member_names.index(b["string"])
            assert law_net.is_string[m] and 0.0 < b["t_s"] <= traj.t[-1]
            assert np.all(traj.member_tension[traj.t > b["t_s"], m] == 0.0)
            assert f"{b['string']} at {b['t_s'] * 1e3:.3f} ms" in rep.text()
        first.append({b["string"] for b in broken if b["t_s"] == broken[0]["t_s"]})
    assert first[0] & first[1]


def test_mujoco_refuses_the_cable_damper_with_a_law(law_net):
    """MuJoCo's cable damper is capped by the tendon's own spring, which a law turns off: the
    combination is refused with what to use instead (the node model carries it)."""
    from tensegrity_mj.mjcf.generator import generate

    net = dataclasses.replace(law_net, string_damping_law="cable")
    with pytest.raises(ValueError, match="analytic backend"):
        generate(net, "flexible", "wall")
