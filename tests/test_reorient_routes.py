"""Connection graph, shortest routes, plan CLI and payload capacity."""

import json

import pytest

from tensegrity_mj.cli import main
from tensegrity_mj.reorient.feasibility import feasibility_map
from tensegrity_mj.reorient.payload import payload_capacity
from tensegrity_mj.reorient.routes import plan_routes, shortest_routes
from tensegrity_mj.reorient.vehicle import reorient_vehicle
from tensegrity_mj.spec import load_spec


@pytest.fixture(scope="module")
def spec():
    return load_spec("experimental_vehicle")


def _bfs_dist(edges, goals):
    dist = {g: 0 for g in goals}
    frontier = list(goals)
    while frontier:
        nxt = []
        for b in frontier:
            for a, bb in edges:
                if bb == b and a not in dist:
                    dist[a] = dist[b] + 1
                    nxt.append(a)
        frontier = nxt
    return dist


def test_routes_are_shortest_and_use_feasible_rotations(spec):
    fmap = feasibility_map(reorient_vehicle(spec))
    plan = plan_routes(fmap)
    edges = {(a, b) for a, b, _ in plan.feasible_pairs}
    dist = _bfs_dist(edges, (4, 9))
    assert plan.unreachable == [] and len(plan.routes) == 20
    for f, r in plan.routes.items():
        assert r[0] == f and r[-1] in (4, 9)
        assert len(r) - 1 == dist[f]
        assert all((a, b) in edges for a, b in zip(r, r[1:]))
    # With the CoM offset, 16 -> 2 and 16 -> 7 are infeasible: 16 needs 5 rotations.
    assert plan.routes[16] == [16, 17, 13, 5, 7, 9] or len(plan.routes[16]) == 6
    assert len(plan.longest_route) == 6


def test_unreachable_faces_reported():
    edges = {(0, 2): 0.5, (2, 4): 0.5, (1, 0): 0.3}
    routes, unreachable = shortest_routes(edges, (4, 9))
    assert routes[1] == [1, 0, 2, 4] and routes[9] == [9]
    assert 3 in unreachable and 1 not in unreachable


def test_plan_cli_writes_the_issue_keys(tmp_path):
    out = tmp_path / "plan.json"
    fig = tmp_path / "plan.png"
    assert (
        main(
            [
                "plan",
                "--spec",
                "experimental_vehicle",
                "--com-offset",
                "0,0,0",
                "--json",
                str(out),
                "--figure",
                str(fig),
            ]
        )
        == 0
    )
    d = json.loads(out.read_text())
    assert {"feasible_pairs", "infeasible_pairs", "routes", "unreachable"} <= set(d)
    assert len(d["feasible_pairs"]) == 56 and sorted(map(tuple, d["infeasible_pairs"])) == [
        (0, 1),
        (1, 0),
        (5, 6),
        (6, 5),
    ]
    assert all(r[-1] in (4, 9) for r in d["routes"].values()) and d["unreachable"] == []
    assert fig.stat().st_size > 10_000


def test_payload_capacity_is_the_route_bottleneck(spec):
    v = reorient_vehicle(spec, com_offset_m=(0, 0, 0))
    cap = payload_capacity(v)
    assert cap.capacity_kg > cap.capacity_zero_sum_kg > 0
    for mass, zero in ((cap.capacity_kg, False), (cap.capacity_zero_sum_kg, True)):
        below = plan_routes(feasibility_map(v.with_payload(mass - 2e-4), zero_thrust_sum=zero))
        above = plan_routes(feasibility_map(v.with_payload(mass + 2e-3), zero_thrust_sum=zero))
        assert below.unreachable == [] and above.unreachable != []
    # Paper Sec. IV-B (its planner assumes zero CoM offset): the planned paths fail beyond 12 g
    # with the zero-thrust-sum constraint and beyond 30 g without it.
    assert cap.fixed_routes_zero_sum_kg == pytest.approx(0.012, abs=0.001)
    assert cap.fixed_routes_kg == pytest.approx(0.030, abs=0.001)
    assert cap.capacity_kg >= cap.fixed_routes_kg
