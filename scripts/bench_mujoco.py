"""Benchmark the MuJoCo backend (issue 3, item 8) and reprint the timestep study.

Prints: physics steps per second of the flexible and rigid models; wall-clock of the reference
wall case (0.05 s budget, stops at rebound) against the node model in the same process; a 1 s
drop of the experimental vehicle; a batch of wall collisions (random attitudes, seeded) on 1 and
2 threads (collisions per second); and the timestep study (accuracy and energy drift per step).

Wall-clock depends on what else runs on the machine, so every figure is also given as CPU time
of this process (``time.process_time``, all threads), and the machine's load average is printed.

Usage::

    python scripts/bench_mujoco.py [--batch 100] [--repeat 3] [--no-timestep-study]
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np

from tensegrity_mj.analytic.solver import simulate as simulate_analytic
from tensegrity_mj.frames import parse_attitude
from tensegrity_mj.mjcf import generate
from tensegrity_mj.network import build_tensegrity
from tensegrity_mj.scenario import drop_scenario, wall_scenario
from tensegrity_mj.sim import model_for, place, simulate, simulate_batch
from tensegrity_mj.spec import load_spec
from tensegrity_mj.study.crosscheck import random_attitudes
from tensegrity_mj.study.timestep import measure


def timed(fn, repeat: int):
    """(median wall s, median CPU s, last result) over ``repeat`` calls."""
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return float(np.median(walls)), float(np.median(cpus)), out


def steps_per_second(
    model: mujoco.MjModel, state: np.ndarray | None, nstep: int
) -> tuple[float, float]:
    d = mujoco.MjData(model)
    if state is not None:
        mujoco.mj_setState(model, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    w0, c0 = time.perf_counter(), time.process_time()
    mujoco.mj_step(model, d, nstep=nstep)
    return nstep / (time.perf_counter() - w0), nstep / (time.process_time() - c0)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=100, help="wall collisions in the batch benchmark")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-timestep-study", action="store_true")
    args = p.parse_args(argv)

    print(
        f"mujoco {mujoco.__version__}, {os.cpu_count()} cores, load average "
        f"{os.getloadavg()[0]:.1f} (figures scale with contention; CPU time is less affected)"
    )
    spec = load_spec("reference_wall")
    net = build_tensegrity(spec)
    sc = wall_scenario(spec, 5.0, parse_attitude("yaw=-90,roll=45"))

    # 1. Steps per second.
    gm = model_for(net, sc)
    model, state = place(gm, sc)
    print(f"\n1. physics steps per second (one thread), timestep {model.opt.timestep * 1e6:g} us")
    w, c = steps_per_second(model, state, 5000)
    print(
        f"   flexible wall model, 16 nodes / {model.nv} dof / {model.ntendon} tendons / "
        f"{model.nsensor} sensors, in contact: {w:9.0f} steps/s wall, {c:9.0f} steps/s CPU"
    )
    bare = generate(net, "flexible", None, gravity=False).model
    w, c = steps_per_second(bare, None, 5000)
    print(
        f"   flexible model without scene or recording sensors:          {w:9.0f} steps/s wall, "
        f"{c:9.0f} steps/s CPU"
    )
    rigid = generate(net, "rigid", "ground").model
    w, c = steps_per_second(rigid, None, 20000)
    print(
        f"   rigid model on the ground (1 ms step):                      {w:9.0f} steps/s wall, "
        f"{c:9.0f} steps/s CPU"
    )

    # 2. Reference wall case.
    print("\n2. reference wall case (5 m/s, yaw -90 roll 45; stops at rebound, 0.05 s budget)")
    w_mj, c_mj, tr = timed(lambda: simulate(net, sc), args.repeat)
    w_an, c_an, ta = timed(lambda: simulate_analytic(net, sc), 1)
    print(
        f"   MuJoCo:     {w_mj:.3f} s wall, {c_mj:.3f} s CPU for {tr.t[-1] * 1e3:.2f} ms simulated "
        f"({tr.extras['steps']} steps; target <= 0.25 s)"
    )
    print(
        f"   node model: {w_an:.3f} s wall, {c_an:.3f} s CPU for {ta.t[-1] * 1e3:.2f} ms (Radau)  "
        f"-> MuJoCo {w_an / w_mj:.1f}x faster"
    )
    sc_full = wall_scenario(spec, 5.0, parse_attitude("yaw=-90,roll=45"))
    w_full, c_full, trf = timed(lambda: simulate(net, sc_full, terminate=False), 1)
    print(
        f"   MuJoCo, the full 0.05 s without the rebound stop: {w_full:.3f} s wall, "
        f"{c_full:.3f} s CPU"
    )
    model_for.__globals__["_CACHE"].clear()
    w_gen, c_gen, _ = timed(lambda: model_for(net, sc), 1)
    print(f"   model generation (MjSpec build + two compiles, cached afterwards): {w_gen:.3f} s")

    # 3. One second of a drop.
    ev = load_spec("experimental_vehicle")
    net_ev = build_tensegrity(ev)
    drop = drop_scenario(
        ev, height_m=7.0, attitude=parse_attitude("roll=30,pitch=20"), duration_s=1.0
    )
    w_d, c_d, td = timed(lambda: simulate(net_ev, drop, record_every=25, terminate=False), 1)
    print(
        f"\n3. 1 s drop of the experimental vehicle from 7 m (11.7 m/s), bounce and settle, step "
        f"{td.extras['timestep_s'] * 1e6:g} us ({td.extras['steps']} steps): {w_d:.2f} s wall, "
        f"{c_d:.2f} s CPU; at rest at the end: centre-of-mass speed "
        f"{np.linalg.norm(td.com_velocity[-1]) * 1e3:.1f} mm/s"
    )
    w_r, c_r, trd = timed(lambda: simulate(net_ev, drop), 1)
    print(
        f"   the same drop stopped at rebound ({trd.t[-1] * 1e3:.1f} ms): {w_r:.3f} s wall, "
        f"{c_r:.3f} s CPU"
    )

    # 4. Batch of wall collisions.
    atts = random_attitudes(args.batch, args.seed)
    batch = [wall_scenario(spec, 5.0, a) for a in atts]
    print(
        f"\n4. batch of {args.batch} wall collisions (random attitudes, seed {args.seed}), "
        "mujoco.rollout"
    )
    for nthread in (1, 2):
        w0, c0 = time.perf_counter(), time.process_time()
        trajs = simulate_batch(net, batch, nthread=nthread)
        w_b, c_b = time.perf_counter() - w0, time.process_time() - c0
        sim_ms = np.mean([t.t[-1] for t in trajs]) * 1e3
        print(
            f"   {nthread} thread(s): {w_b:.2f} s wall ({args.batch / w_b:.1f} collisions/s), "
            f"{c_b:.2f} s CPU; mean collision {sim_ms:.2f} ms simulated"
        )

    # 5. Timestep study.
    if not args.no_timestep_study:
        print(
            "\n5. timestep study, reference wall case: relative peak differences vs the node model "
            "(rtol 1e-7), energy drift with all damping off"
        )
        print(
            "   integrator   step   omega*dt   string     rod   bending  coll.time"
            "   energy min/max    wall"
        )
        for r in measure(
            net, sc, steps_s=(1e-6, 2e-6, 4e-6, 8e-6, 12e-6), integrators=("euler", "implicitfast")
        ):
            if "unstable" in r and "string" not in r:
                print(
                    f"   {r['integrator']:12s} {r['timestep_s'] * 1e6:4.1f}us "
                    f"{r['omega_dt']:6.2f}    unstable: {r['unstable'][:70]}"
                )
                continue
            flag = "   UNSTABLE" if "unstable" in r else ""
            print(
                f"   {r['integrator']:12s} {r['timestep_s'] * 1e6:4.1f}us {r['omega_dt']:6.2f}   "
                f"{r['string'] * 100:+6.2f}% {r['rod'] * 100:+6.2f}% {r['bending'] * 100:+6.2f}%  "
                f"{r['collision_time'] * 100:+6.2f}%    {r.get('energy_min', np.nan) * 100:+5.2f}/"
                f"{r.get('energy_max', np.nan) * 100:+5.2f}%  {r['wall_clock_s']:.3f}s{flag}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
