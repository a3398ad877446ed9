"""The resumable parallel sweep runner: same numbers for any worker count, resume after a kill."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from functools import partial

import numpy as np
import pytest

from tensegrity_mj.errors import UserError
from tensegrity_mj.runner.sweep import (
    LocalExecutor,
    ResultsWriter,
    SerialExecutor,
    make_executor,
    read_results,
    run_sweep,
    sample_rng,
)
from tensegrity_mj.versions import LIBRARIES, library_versions


def toy_task(seed: int, index: int) -> list[dict]:
    """A task whose numbers depend on (seed, index) only: a damped oscillator's peak."""
    rng = sample_rng(seed, index)
    omega, zeta = rng.uniform(1.0, 10.0), rng.uniform(0.01, 0.5)
    t = np.linspace(0.0, 10.0, 2001)
    x = np.exp(-zeta * omega * t) * np.cos(omega * np.sqrt(1 - zeta**2) * t)
    return [
        {"part": "a", "peak": float(np.abs(np.diff(x)).max()), "omega": omega},
        {"part": "b", "zeta": zeta},
    ]


def test_sample_rng_depends_on_seed_and_index_only():
    a = [sample_rng(7, i).random() for i in range(5)]
    b = [sample_rng(7, i).random() for i in reversed(range(5))][::-1]
    assert a == b
    assert len(set(a)) == 5
    assert sample_rng(8, 0).random() != a[0]
    with pytest.raises(ValueError, match="seed"):
        sample_rng(-1, 0)


def test_one_and_two_workers_give_identical_files(tmp_path):
    task = partial(toy_task, 3)
    r1 = run_sweep(
        task,
        range(12),
        tmp_path / "w1",
        config={"seed": 3},
        executor=SerialExecutor(),
        progress=False,
    )
    with LocalExecutor(2) as ex:
        r2 = run_sweep(
            task, range(12), tmp_path / "w2", config={"seed": 3}, executor=ex, progress=False
        )
    assert r1 == r2
    assert [r["index"] for r in r1] == [i for i in range(12) for _ in range(2)]
    # The final file lists samples in index order whatever order they finished in.
    assert (tmp_path / "w1" / "results.jsonl").read_bytes() == (
        tmp_path / "w2" / "results.jsonl"
    ).read_bytes()


def test_resume_runs_only_missing_samples_and_refuses_other_config(tmp_path):
    calls = []

    def counting(i):
        calls.append(i)
        return toy_task(0, i)

    run_sweep(
        counting, range(5), tmp_path, config={"seed": 0}, executor=SerialExecutor(), progress=False
    )
    assert calls == list(range(5))
    calls.clear()
    out = run_sweep(
        counting, range(5), tmp_path, config={"seed": 0}, executor=SerialExecutor(), progress=False
    )
    assert calls == [] and len(out) == 10
    out = run_sweep(
        counting, range(8), tmp_path, config={"seed": 0}, executor=SerialExecutor(), progress=False
    )
    assert calls == [5, 6, 7] and len(out) == 16  # extending a sweep redoes nothing
    calls.clear()
    out = run_sweep(
        counting, range(3), tmp_path, config={"seed": 0}, executor=SerialExecutor(), progress=False
    )
    assert calls == [] and [r["index"] for r in out] == [0, 0, 1, 1, 2, 2]
    assert (
        len(read_results(tmp_path / "results.jsonl")) == 16
    )  # a shorter re-run keeps the rest on file
    with pytest.raises(ValueError, match="different sweep.*seed"):
        run_sweep(
            counting,
            range(5),
            tmp_path,
            config={"seed": 1},
            executor=SerialExecutor(),
            progress=False,
        )


def test_torn_last_line_and_short_sample_are_rerun(tmp_path):
    ref = run_sweep(
        partial(toy_task, 1),
        range(4),
        tmp_path / "ref",
        config={},
        executor=SerialExecutor(),
        progress=False,
    )
    # Simulate a crash: samples 0, 1 complete, sample 2 has one record, then a torn line.
    d = tmp_path / "crash"
    d.mkdir()
    lines = [json.dumps(r) for r in ref[:5]]
    (d / "results.jsonl").write_text("\n".join(lines) + "\n" + lines[-1][:17])
    assert len(read_results(d / "results.jsonl")) == 5  # torn tail skipped
    calls = []

    def counting(i):
        calls.append(i)
        return toy_task(1, i)

    out = run_sweep(
        counting,
        range(4),
        d,
        config={},
        executor=SerialExecutor(),
        records_per_sample=2,
        progress=False,
    )
    assert sorted(calls) == [2, 3]
    assert out == ref
    assert read_results(d / "results.jsonl") == ref


def test_corrupt_middle_line_is_an_error(tmp_path):
    p = tmp_path / "results.jsonl"
    p.write_text('{"index": 0}\nnot json\n{"index": 1}\n')
    with pytest.raises(ValueError, match="line 2 is not JSON"):
        read_results(p)


def test_writer_appends_whole_samples(tmp_path):
    p = tmp_path / "r.jsonl"
    with ResultsWriter(p) as w:
        w.append([{"index": 0, "x": np.float64(1.5)}, {"index": 0, "x": np.arange(2)}])
    assert read_results(p) == [{"index": 0, "x": 1.5}, {"index": 0, "x": [0, 1]}]


def test_unknown_executor_and_bad_worker_count():
    with pytest.raises(ValueError, match="executor 'spark' is unknown"):
        make_executor("spark")
    with pytest.raises(ValueError, match="workers"):
        LocalExecutor(0)


SCRIPT = textwrap.dedent("""
    import os, sys, time
    from functools import partial
    sys.path.insert(0, {test_dir!r})
    from test_sweep import toy_task
    from tensegrity_mj.runner.sweep import LocalExecutor, run_sweep

    def slow(i):
        with open({calls!r}, "a") as fh:
            fh.write(f"{{i}}\\n")
        time.sleep(0.05)
        while i >= 12 and not os.path.exists({gate!r}):  # the first run is killed in here
            time.sleep(0.02)
        return toy_task(5, i)

    with LocalExecutor(2) as ex:
        run_sweep(slow, range(24), {out!r}, config={{"seed": 5}}, executor=ex, progress=False)
""")


def test_kill_and_resume_loses_nothing_and_redoes_nothing(tmp_path):
    out = tmp_path / "sweep"
    calls = tmp_path / "calls.txt"
    script = tmp_path / "run.py"
    gate = tmp_path / "gate"  # samples 12 on wait for it: the kill lands mid-sweep on any load
    script.write_text(
        SCRIPT.format(
            test_dir=os.path.dirname(__file__), calls=str(calls), out=str(out), gate=str(gate)
        )
    )
    proc = subprocess.Popen([sys.executable, str(script)], start_new_session=True)
    results = out / "results.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline:
        if results.exists() and len({r["index"] for r in read_results(results)}) >= 8:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the run and its workers, mid-sweep
    proc.wait()
    saved = {r["index"] for r in read_results(results)}
    assert 8 <= len(saved) <= 12 and saved <= set(range(12))
    first_calls = calls.read_text().split()
    calls.write_text("")
    gate.touch()
    subprocess.run([sys.executable, str(script)], check=True, timeout=120)
    second_calls = [int(i) for i in calls.read_text().split()]
    assert not saved & set(second_calls), "a saved sample was run again"
    assert saved | set(second_calls) == set(range(24))
    ref = run_sweep(
        partial(toy_task, 5),
        range(24),
        tmp_path / "ref",
        config={"seed": 5},
        executor=SerialExecutor(),
        progress=False,
    )
    assert read_results(results) == ref
    assert len(first_calls) >= len(saved)


def test_new_optional_config_field_at_default_still_resumes(tmp_path):
    run_sweep(
        partial(toy_task, 0),
        range(2),
        tmp_path,
        config={"spec": {"a": 1}},
        executor=SerialExecutor(),
        progress=False,
    )
    out = run_sweep(
        partial(toy_task, 0),
        range(2),
        tmp_path,
        config={"spec": {"a": 1, "new_field": None, "other": ""}},
        executor=SerialExecutor(),
        progress=False,
    )
    assert len(out) == 4
    with pytest.raises(ValueError, match="differs in: spec"):
        run_sweep(
            partial(toy_task, 0),
            range(2),
            tmp_path,
            config={"spec": {"a": 1, "new_field": 2}},
            executor=SerialExecutor(),
            progress=False,
        )


def test_every_record_carries_the_library_versions(tmp_path):
    """In memory and on file, per-sample and shared: the versions the sample ran under."""
    versions = library_versions()
    assert {"tensegrity_mj", "python", *LIBRARIES} == set(versions)
    assert {"mujoco", "numpy", "scipy", "numba"} <= set(LIBRARIES)
    import mujoco
    import numpy

    assert versions["mujoco"] == mujoco.__version__ and versions["numpy"] == numpy.__version__
    kw = dict(executor=SerialExecutor(), progress=False)
    in_memory = run_sweep(partial(toy_task, 0), range(2), None, **kw)
    owned = run_sweep(partial(toy_task, 0), range(2), tmp_path / "own", config={"a": 1}, **kw)
    shared = run_sweep(
        lambda i: [{"i": i}], range(2), tmp_path / "shared", config={"a": 1}, shared=True, **kw
    )
    on_file = read_results(tmp_path / "own" / "results.jsonl")
    for rec in in_memory + owned + shared + on_file:
        assert rec["versions"] == versions


def test_a_mujoco_sweep_does_not_resume_under_another_mujoco_version(tmp_path, monkeypatch):
    """``versions_of=("mujoco",)`` (a MuJoCo backend's sweep) keys the folder on MuJoCo's version:
    another version is refused with both named; a sweep that keys on none (the node model)
    resumes."""
    import mujoco

    recorded = mujoco.__version__
    kw = dict(config={"spec": "x"}, executor=SerialExecutor(), progress=False)
    mj, node = tmp_path / "mujoco", tmp_path / "node"
    run_sweep(partial(toy_task, 0), range(2), mj, versions_of=("mujoco",), **kw)
    run_sweep(partial(toy_task, 0), range(2), node, **kw)
    assert json.loads((mj / "sweep.json").read_text())["versions"] == {"mujoco": recorded}
    assert "versions" not in json.loads((node / "sweep.json").read_text())
    monkeypatch.setattr(mujoco, "__version__", "99.0.0")
    with pytest.raises(UserError) as err:
        run_sweep(partial(toy_task, 0), range(3), mj, versions_of=("mujoco",), **kw)
    text = str(err.value)
    assert f"run under mujoco {recorded}" in text and "this run has mujoco 99.0.0" in text
    assert "use a new --out folder" in text and f"mujoco=={recorded}" in text
    assert len(read_results(mj / "results.jsonl")) == 4  # nothing ran, nothing was written
    assert len(run_sweep(partial(toy_task, 0), range(3), node, **kw)) == 6  # resumed
    # A folder from before versions were recorded: its MuJoCo version is unknown.
    config = json.loads((mj / "sweep.json").read_text())
    del config["versions"]
    (mj / "sweep.json").write_text(json.dumps(config))
    with pytest.raises(UserError, match="no recorded mujoco version; this run has mujoco 99.0.0"):
        run_sweep(partial(toy_task, 0), range(2), mj, versions_of=("mujoco",), **kw)
    # Another setting changed as well: the ordinary refusal, naming every key that differs.
    with pytest.raises(ValueError, match="differs in: spec, versions"):
        run_sweep(
            partial(toy_task, 0),
            range(2),
            node,
            **{**kw, "config": {"spec": "y"}},
            versions_of=("mujoco",),
        )


def test_second_writer_is_refused_while_the_first_runs(tmp_path):
    """Two runs into one folder: the second is refused with a message while the first holds the
    folder's lock; once the first ends (the kernel drops its lock) the folder resumes normally."""
    from tensegrity_mj.runner.sweep import FolderLock, SweepLocked

    with FolderLock(tmp_path):
        with pytest.raises(
            SweepLocked, match=f"being written by another run \\(pid {os.getpid()}\\)"
        ):
            run_sweep(
                partial(toy_task, 0),
                range(2),
                tmp_path,
                config={"seed": 0},
                executor=SerialExecutor(),
                progress=False,
            )
    assert (
        len(
            run_sweep(
                partial(toy_task, 0),
                range(2),
                tmp_path,
                config={"seed": 0},
                executor=SerialExecutor(),
                progress=False,
            )
        )
        == 4
    )


def test_a_sample_written_twice_counts_once(tmp_path, table1_spec):
    """A results file with a sample appended twice (two unlocked writers): the resume keeps one
    copy, and a study summary never counts a sample twice."""
    from tensegrity_mj.study.montecarlo import summarize

    ref = run_sweep(
        partial(toy_task, 1),
        range(3),
        tmp_path,
        config={"seed": 1},
        executor=SerialExecutor(),
        records_per_sample=2,
        progress=False,
    )
    path = tmp_path / "results.jsonl"
    with path.open("a") as fh:  # sample 1 again, as a second writer left it
        for r in ref[2:4]:
            fh.write(json.dumps({**r, "peak": -1.0}) + "\n")
    again = run_sweep(
        partial(toy_task, 1),
        range(3),
        tmp_path,
        config={"seed": 1},
        executor=SerialExecutor(),
        records_per_sample=2,
        progress=False,
    )
    assert again == ref and read_results(path) == ref
    recs = [
        {"index": i, "vehicle": v, "max_stress_Pa": s, "member": "m", "node": 0}
        for i, v, s in (
            (0, "tensegrity", 10.0),
            (0, "prop_guard", 20.0),
            (1, "tensegrity", 30.0),
            (1, "prop_guard", 40.0),
            (1, "tensegrity", 99.0),
        )
    ]
    s = summarize(recs)
    assert s["samples"] == 2 and s["vehicles"]["tensegrity"]["n"] == 2
    assert s["vehicles"]["tensegrity"]["mean_max_stress_Pa"] == pytest.approx(20.0)


def _interrupting_task(index: int) -> list[dict]:
    if index == 2:
        raise KeyboardInterrupt
    return [{"value": index}]


def test_ctrl_c_says_what_was_kept_and_how_to_resume(tmp_path):
    from tensegrity_mj.runner.sweep import SweepInterrupted

    with pytest.raises(
        SweepInterrupted,
        match=r"interrupted: 2 of 4 samples are saved in .*results.jsonl; run "
        r"the same command again to resume",
    ):
        run_sweep(_interrupting_task, range(4), tmp_path, executor=SerialExecutor(), progress=False)
    assert [r["index"] for r in read_results(tmp_path / "results.jsonl")] == [0, 1]


def test_ctrl_c_in_the_cli_exits_130_with_the_message(monkeypatch, capsys):
    from tensegrity_mj import cli
    from tensegrity_mj.runner import sweep

    def interrupted(*args, **kwargs):
        raise sweep.SweepInterrupted(
            "interrupted: 3 of 8 samples are saved in X; run the same command again"
        )

    monkeypatch.setattr(sweep, "run_sweep", interrupted)
    monkeypatch.setattr("tensegrity_mj.study.montecarlo.run_sweep", interrupted)
    assert (
        cli.main(["study", "montecarlo", "--samples", "8", "--out", "unused", "--no-progress"])
        == 130
    )
    assert "3 of 8 samples are saved" in capsys.readouterr().err
