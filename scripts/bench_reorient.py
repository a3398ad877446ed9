"""Benchmarks of the re-orientation chain (issue 4), printed as figures.

    python scripts/bench_reorient.py [--spec experimental_vehicle] [--quick]
        [--json runs/bench_reorient.json]

1. Mixer call time per backend (median, p99): on the torque commands of a closed-loop episode
   (start face 12, the mixer as the controller calls it) and on the 100 x 100 Fig. 10 grid
   (mostly saturated), with the closed-form stage 1 (default) and with every stage through the QP
   backend. Target: median <= 20 us for the default.
2. Full feasibility map, 60 ordered pairs x 16 sign patterns (target <= 0.5 s; the paper's
   released code: about 5 s).
3. Payload analysis, with and without zero thrust sum (target <= 2 s; paper's code: 32 s).
4. 100 x 100 converter comparison, three methods (target <= 5 s; paper's code: 23 min).
5. Closed loop from the 18 non-takeoff faces: real-time factor, wall clock and CPU time
   (target >= 10x). Wall-clock figures depend on what else runs on the machine; the CPU-time
   factor is printed beside them.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from tensegrity_mj.reorient import mixer as mixer_mod
from tensegrity_mj.reorient.closed_loop import run_all_faces, run_reorientation
from tensegrity_mj.reorient.converters import compare_converters
from tensegrity_mj.reorient.env import ReorientConfig
from tensegrity_mj.reorient.feasibility import feasibility_map
from tensegrity_mj.reorient.payload import payload_capacity
from tensegrity_mj.reorient.rotation import face_rotation
from tensegrity_mj.reorient.vehicle import reorient_vehicle
from tensegrity_mj.spec import load_spec


def _stats(samples_s, cpu_s=None) -> dict:
    a = np.asarray(samples_s) * 1e6
    out = {
        "median_us": float(np.median(a)),
        "p99_us": float(np.percentile(a, 99)),
        "n": int(len(a)),
    }
    if cpu_s is not None:  # thread CPU time: excludes time the OS gave to other processes
        c = np.asarray(cpu_s) * 1e6
        out.update(cpu_median_us=float(np.median(c)), cpu_p99_us=float(np.percentile(c, 99)))
    return out


def bench_mixer(spec, vehicle, quick: bool) -> dict:
    # Record the controller's calls during one episode.
    calls = []
    original = mixer_mod.ThrustMixer.mix

    def recording(self, tau, thrust_sum_range_N=None):
        calls.append((self, np.array(tau), thrust_sum_range_N))
        return original(self, tau, thrust_sum_range_N)

    mixer_mod.ThrustMixer.mix = recording
    try:
        run_reorientation(spec, 12, vehicle=vehicle)
    finally:
        mixer_mod.ThrustMixer.mix = original
    grid = compare_converters(vehicle, 3, 4, n=30 if quick else 100)
    rot = face_rotation(vehicle, 3, 4)
    e1, e2 = grid.axis1, grid.axis2
    g1, g2 = np.meshgrid(grid.tau1_Nm, grid.tau2_Nm)
    grid_tau = g1.reshape(-1, 1) * e1 + g2.reshape(-1, 1) * e2
    out = {}
    for solver in ("daqp", "osqp"):
        for closed_form in (True, False):
            key = f"{solver}{'' if closed_form else ' (all stages QP)'}"
            mixers = {}
            times, cpu, stages = [], [], []
            stream = calls if solver == "daqp" or not quick else calls[:200]
            for m, tau, rng in stream:
                pair = id(m)
                if pair not in mixers:
                    mixers[pair] = mixer_mod.ThrustMixer(
                        m.arms, m.handedness, *m.kappa, m.f_min, m.f_max, solver
                    )
                    mixers[pair].closed_form = closed_form
                mm = mixers[pair]
                c0, t0 = time.thread_time(), time.perf_counter()
                res = mm.mix(tau, rng)
                times.append(time.perf_counter() - t0)
                cpu.append(time.thread_time() - c0)
                stages.append(res.stage)
            gm = mixer_mod.ThrustMixer.for_rotation(vehicle, rot, solver)
            gm.closed_form = closed_form
            sub = grid_tau if solver == "daqp" and closed_form else grid_tau[::7]
            gt, gc = [], []
            for tau in sub:
                c0, t0 = time.thread_time(), time.perf_counter()
                gm.mix(tau)
                gt.append(time.perf_counter() - t0)
                gc.append(time.thread_time() - c0)
            out[key] = {
                "closed_loop": {
                    **_stats(times, cpu),
                    "stage2_fraction": float(np.mean(np.array(stages) == 2)),
                },
                "fig10_grid": _stats(gt, gc),
            }
            cl, grid10 = out[key]["closed_loop"], out[key]["fig10_grid"]
            print(
                f"  mixer {key:24s} closed-loop commands: median {cl['median_us']:7.1f} us, "
                f"p99 {cl['p99_us']:8.1f} us (n = {len(times)}, stage 2: "
                f"{100 * cl['stage2_fraction']:.1f} %); Fig. 10 grid: median "
                f"{grid10['median_us']:8.1f} us, p99 {grid10['p99_us']:8.1f} us; "
                f"CPU time: median {cl['cpu_median_us']:.1f} us, p99 {cl['cpu_p99_us']:.1f} us",
                flush=True,
            )
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spec", default="experimental_vehicle")
    p.add_argument("--quick", action="store_true", help="smaller samples (smoke run)")
    p.add_argument("--json", default="runs/bench_reorient.json")
    a = p.parse_args(argv)

    spec = load_spec(a.spec)
    vehicle = reorient_vehicle(spec)
    print(f"{spec.name}; {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    res: dict = {"spec": spec.name, "load_average_start": os.getloadavg()[0]}

    print("1. thrust mixer")
    res["mixer"] = bench_mixer(spec, vehicle, a.quick)

    reps = 2 if a.quick else 5
    t = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fmap = feasibility_map(vehicle)
        t.append(time.perf_counter() - t0)
    res["feasibility_map_s"] = float(np.median(t))
    print(
        f"2. feasibility map: {np.median(t):.3f} s median of {reps} (min {min(t):.3f} s; target "
        f"0.5 s, paper's code ~5 s): {len(fmap.feasible_pairs)} feasible pairs"
    )

    t = []
    for _ in range(max(1, reps // 2)):
        t0 = time.perf_counter()
        cap = payload_capacity(vehicle)
        t.append(time.perf_counter() - t0)
    res["payload_s"] = float(np.median(t))
    res["payload_kg"] = {"free": cap.capacity_kg, "zero_thrust_sum": cap.capacity_zero_sum_kg}
    print(
        f"3. payload analysis: {np.median(t):.3f} s (target 2 s, paper's code 32 s): {cap.text()}"
    )

    n = 30 if a.quick else 100
    t0 = time.perf_counter()
    cmp = compare_converters(vehicle, 3, 4, n=n)
    res["converters_s"] = time.perf_counter() - t0
    res["converters"] = cmp.summary()
    print(
        f"4. converter comparison {n} x {n}, three methods: {res['converters_s']:.2f} s "
        "(target 5 s, paper's code 23 min); "
        + "; ".join(
            f"{k}: error-free {100 * v['error_free_fraction']:.1f} %, {v['time_s']:.2f} s"
            for k, v in cmp.summary().items()
        )
    )
    v0 = reorient_vehicle(spec, com_offset_m=(0.0, 0.0, 0.0))  # the released analysis' CoM
    for grid, scoring in (("paper", "real"), ("paper", "released"), ("reachable", "released")):
        c = compare_converters(v0, 3, 4, n=n, grid=grid, scoring=scoring)
        res[f"converters_{grid}_{scoring}"] = c.summary()
        print(
            f"   {grid} grid, {scoring} scoring (CoM 0): "
            + "; ".join(
                f"{k.split(' (')[0]}: error-free {100 * f:.1f} %, mean error {e:.3f}"
                for k, f, e in zip(c.summary(), c.error_free_fraction, c.mean_error_rate)
            )
        )

    faces = [3, 12, 16] if a.quick else None
    c0, w0 = time.process_time(), time.perf_counter()
    runs = run_all_faces(spec, ReorientConfig.from_spec(spec), faces=faces)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    sim = sum(r.time_s for r in runs)
    res["closed_loop"] = {
        "episodes": len(runs),
        "successes": sum(r.success for r in runs),
        "simulated_s": sim,
        "wall_s": wall,
        "cpu_s": cpu,
        "realtime_factor_wall": sim / wall,
        "realtime_factor_cpu": sim / cpu,
        "load_average_end": os.getloadavg()[0],
    }
    print(
        f"5. closed loop, {len(runs)} start faces: {sum(r.success for r in runs)} successes; "
        f"{sim:.1f} s simulated in {wall:.1f} s wall ({sim / wall:.1f}x real time) / {cpu:.1f} s "
        f"CPU ({sim / cpu:.1f}x); target 10x; load average {os.getloadavg()[0]:.1f}"
    )
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(res, indent=1))
    print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
