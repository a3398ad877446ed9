"""A resumable, parallel sweep runner for sample studies (Monte Carlo, wall and drop sweeps).

A sweep is a list of sample indices and a picklable task ``task(index) -> list[dict]`` whose
result depends on the index alone (its random inputs are drawn from ``sample_rng(seed, index)``),
so a sweep gives the same numbers whatever the number of workers or the order samples finish in.

Results go to ``DIR/results.jsonl``: one JSON object a line, every object carries ``index``.
Each finished sample's lines are appended with a single ``write`` system call and flushed at
once, so an interrupted sweep loses at most the samples that were running. Running the same sweep
again with the same ``DIR`` resumes: finished samples are read back, a torn last line is cut off,
and only the missing samples run (also when the sample count grew: a sweep can be extended). ``DIR/sweep.json`` holds the sweep's configuration; resuming
with a different configuration is refused. Once every sample is done the file is rewritten in
index order (atomically), so it reads in the order the samples were given.

Executors hide where samples run. :class:`LocalExecutor` uses a process pool over the local
cores (or runs in-process with one worker); a cluster executor (Dask, Ray) only has to implement
:meth:`Executor.imap_unordered` and can be registered in :data:`EXECUTORS` without touching study
code.
"""

from __future__ import annotations

import abc
import concurrent.futures as cf
import json
import multiprocessing
import os
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

import numpy as np

RESULTS_FILE = "results.jsonl"
CONFIG_FILE = "sweep.json"
LOCK_FILE = "sweep.lock"


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; the message says what was kept and that the same command resumes."""


class SweepLocked(ValueError):
    """Another process is writing into the same sweep folder (a user error: exit code 2)."""


class FolderLock:
    """An exclusive, non-blocking lock on ``DIR/sweep.lock`` for the life of one sweep.

    ``fcntl.flock`` is released by the kernel when the process ends, however it ends, so a killed
    run never leaves a stale lock behind; the file itself may stay (it holds the last writer's pid).
    On a system without ``fcntl`` no lock is taken.
    """

    def __init__(self, out_dir: Path):
        self.path = out_dir / LOCK_FILE
        self._fd: int | None = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # pragma: no cover (not POSIX)
            return self
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 64).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise SweepLocked(
                f"{self.path.parent} is being written by another run (pid {holder}); wait for it "
                "to finish or use another --out directory"
            ) from None
        except OSError as exc:  # a file system without locks (some network mounts)
            import warnings

            os.close(fd)
            warnings.warn(
                f"{self.path}: cannot lock the sweep folder ({exc.strerror}); make sure only one run "
                "writes into it",
                RuntimeWarning,
                stacklevel=2,
            )
            return self
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def __exit__(self, *exc):
        if self._fd is not None:
            os.close(self._fd)  # releases the flock
            self._fd = None


def sample_rng(seed: int, index: int) -> np.random.Generator:
    """The random generator of sample ``index`` of a sweep seeded with ``seed``.

    Independent of every other sample (NumPy ``SeedSequence`` spawn key), so sample i's inputs
    depend on (seed, i) only.
    """
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise ValueError(f"seed = {seed!r} is out of range; allowed: integers >= 0")
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(index),)))


# --------------------------------------------------------------------------------------------
# Executors
# --------------------------------------------------------------------------------------------


class Executor(abc.ABC):
    """Where the samples of a sweep run. Subclasses implement :meth:`imap_unordered`."""

    n_workers: int = 1

    @abc.abstractmethod
    def imap_unordered(
        self, fn: Callable[[Any], Any], items: Iterable[Any]
    ) -> Iterator[tuple[Any, Any]]:
        """Yield ``(item, fn(item))`` pairs as they finish, in any order.

        An exception raised by ``fn`` propagates out of the iterator (after the pairs already
        yielded, which the runner has saved).
        """

    def close(self) -> None:
        """Release workers."""

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SerialExecutor(Executor):
    """Runs every sample in this process, in order (debugging, profiling, one core)."""

    n_workers = 1

    def imap_unordered(self, fn, items):
        for item in items:
            yield item, fn(item)


def _worker_init() -> None:
    # Each worker runs one sample at a time on one core: BLAS/OpenMP thread teams would only fight
    # over the cores. A forked worker has the parent's libraries loaded already, so environment
    # variables come too late for them and threadpoolctl sets the running pools; a spawned worker
    # loads SciPy's own OpenBLAS only when it unpickles the task, after this runs, so it is imported
    # here first, and the variables cover whatever loads later.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    import scipy.linalg  # noqa: F401  (loads SciPy's BLAS/LAPACK so the limit below reaches it)
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


class LocalExecutor(Executor):
    """A process pool over the local cores (``workers=None``: all of them).

    At most ``2 * workers`` samples are queued at a time, so an interruption cancels quickly and
    a long sweep does not pickle every task up front.
    """

    def __init__(self, workers: int | None = None, start_method: str | None = None):
        n = (os.cpu_count() or 1) if workers is None else workers
        if not (isinstance(n, int) and n >= 1):
            raise ValueError(f"workers = {workers!r} is out of range; allowed: integers >= 1")
        self.n_workers = n
        self._pool: cf.ProcessPoolExecutor | None = None
        self._start_method = start_method

    def _ensure_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            ctx = multiprocessing.get_context(self._start_method) if self._start_method else None
            self._pool = cf.ProcessPoolExecutor(
                self.n_workers, mp_context=ctx, initializer=_worker_init
            )
        return self._pool

    def imap_unordered(self, fn, items):
        if self.n_workers == 1:
            yield from SerialExecutor().imap_unordered(fn, items)
            return
        pool = self._ensure_pool()
        todo = iter(items)
        pending: dict[cf.Future, Any] = {}

        def top_up():
            while len(pending) < 2 * self.n_workers:
                try:
                    item = next(todo)
                except StopIteration:
                    return
                pending[pool.submit(fn, item)] = item

        top_up()
        try:
            while pending:
                done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    item = pending.pop(fut)
                    yield item, fut.result()
                top_up()
        finally:
            for fut in pending:
                fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


EXECUTORS: dict[str, Callable[..., Executor]] = {
    "local": LocalExecutor,
    "serial": lambda workers=None: SerialExecutor(),
}
"""Executor factories by name; ``make_executor(name, workers)``. Add "dask"/"ray" here."""


def make_executor(name: str = "local", workers: int | None = None) -> Executor:
    """An executor by name (``local``: process pool over the cores; ``serial``: in-process)."""
    if name not in EXECUTORS:
        raise ValueError(f"executor {name!r} is unknown; allowed: {', '.join(EXECUTORS)}")
    return EXECUTORS[name](workers=workers)


# --------------------------------------------------------------------------------------------
# Results file
# --------------------------------------------------------------------------------------------


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def _dumps(record: dict) -> str:
    return json.dumps(record, default=_json_default, allow_nan=True)


def read_results(path: str | Path, repair: bool = False) -> list[dict]:
    """Read a ``results.jsonl``; a torn last line (interrupted write) is skipped.

    Args:
        path: the file (missing file: no records).
        repair: also cut the torn tail off the file, so later appends start on a fresh line.
    """
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    records, good_end, pos = [], 0, 0
    while pos < len(data):
        nl = data.find(b"\n", pos)
        if nl < 0:
            break  # no newline: the last write was cut short
        line = data[pos:nl].strip()
        if line:
            try:
                rec = json.loads(line)
                if not (isinstance(rec, dict) and isinstance(rec.get("index"), int)):
                    line_no = data.count(b"\n", 0, pos) + 1
                    raise ValueError(
                        f"{path}: line {line_no} is not a results record (a JSON object with an "
                        "integer index); the file is not a sweep's results.jsonl or is corrupt"
                    )
                records.append(rec)
            except (json.JSONDecodeError, UnicodeDecodeError):
                if data.find(b"\n", nl + 1) >= 0:  # a bad line followed by good ones is corruption
                    line_no = data.count(b"\n", 0, pos) + 1
                    raise ValueError(
                        f"{path}: line {line_no} is not JSON; "
                        "the results file is corrupt (delete it to start again)"
                    ) from None
                break
        pos = good_end = nl + 1
    if repair and good_end < len(data):
        with open(path, "r+b") as fh:
            fh.truncate(good_end)
    return records


class ResultsWriter:
    """Appends each finished sample's records to a JSONL file with one ``write`` call + flush."""

    def __init__(self, path: str | Path, fsync: bool = False):
        self.path = Path(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        self._fsync = fsync

    def append(self, records: Sequence[dict]) -> None:
        blob = "".join(_dumps(r) + "\n" for r in records).encode()
        view = memoryview(blob)
        while view:  # one call for any sane size; loop is a safeguard
            n = os.write(self._fd, view)
            view = view[n:]
        if self._fsync:
            os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# --------------------------------------------------------------------------------------------
# Runner
# --------------------------------------------------------------------------------------------


def _same_config(old, new) -> bool:
    """Equal configurations, where a key missing from ``old`` and empty in ``new`` (None, "", [] or
    {}) counts as equal (an optional spec field added since the sweep started, at its default)."""
    if isinstance(old, dict) and isinstance(new, dict):
        keys = set(old) | set(new)
        return all(
            _same_config(old[k], new[k])
            if (k in old and k in new)
            else (k not in old and new[k] in (None, "", [], {}))
            for k in keys
        )
    return old == new


def config_differences(old: dict, new: dict) -> list[str]:
    """The top-level keys in which two run configurations differ (``_same_config``'s rule: a key
    new since ``old`` was written and at its empty default does not count)."""
    new = json.loads(json.dumps(new, default=_json_default, sort_keys=True))
    return sorted(k for k in set(old) | set(new) if not _same_config(old.get(k), new.get(k)))


def _check_config(out_dir: Path, config: dict) -> None:
    """Refuse to resume a sweep with another configuration. The sample count may change: samples
    are independent, so a sweep can be extended (or a prefix re-summarised) without redoing any."""
    path = out_dir / CONFIG_FILE
    new = json.loads(json.dumps(config, default=_json_default, sort_keys=True))
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            old = None
        if not isinstance(old, dict):
            raise ValueError(
                f"{path} is not a sweep configuration (empty or not JSON); delete it (and the folder's "
                "results, which it describes) or use another --out directory"
            )
        old.pop("indices", None)  # written by earlier versions; not part of the config
        diff = config_differences(old, new)
        if diff:
            raise ValueError(
                f"{out_dir} holds a different sweep (differs in: {', '.join(diff)}); "
                "use another --out directory or delete this one to start again"
            )
    path.write_text(json.dumps(new, sort_keys=True, indent=1) + "\n")


def run_sweep(
    task: Callable[[int], list[dict]],
    indices: Sequence[int],
    out_dir: str | Path,
    *,
    config: dict | None = None,
    executor: Executor | None = None,
    records_per_sample: int | None = None,
    progress: bool = True,
    desc: str = "samples",
) -> list[dict]:
    """Run ``task`` for every sample index not yet in ``out_dir/results.jsonl``; return all records.

    Args:
        task: picklable ``task(index) -> list[dict]`` (a top-level function or a
            ``functools.partial`` of one); its result must depend on ``index`` only. The runner adds
            ``index`` to every record.
        indices: the sample indices of the sweep, in the order the final file should list them.
        out_dir: directory for ``results.jsonl`` and ``sweep.json`` (created).
        config: JSON-able description of the sweep (seed, spec, backend, ...); resuming with a
            different one raises ``ValueError``.
        executor: where samples run (default: :class:`LocalExecutor` over all cores).
        records_per_sample: when given, a sample with fewer records on file counts as unfinished.
        progress: show a tqdm bar.
        desc: the bar's label.

    Returns:
        Every record of ``indices``, in that order (records of one sample in task order). Records of
        other indices already on file (a longer earlier run) stay in the file, after these.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    indices = [int(i) for i in indices]
    if len(set(indices)) != len(indices):
        raise ValueError("sweep indices must be unique")
    with FolderLock(out_dir):
        return _run_locked(
            task, indices, out_dir, config, executor, records_per_sample, progress, desc
        )


def _run_locked(
    task, indices, out_dir: Path, config, executor, records_per_sample, progress, desc
) -> list[dict]:
    _check_config(out_dir, config or {})
    path = out_dir / RESULTS_FILE
    by_index: dict[int, list[dict]] = {}
    for rec in read_results(path, repair=True):
        by_index.setdefault(int(rec["index"]), []).append(rec)
    wanted = set(indices)
    if records_per_sample is not None:
        torn = [i for i, recs in by_index.items() if len(recs) < records_per_sample]
        doubled = [i for i, recs in by_index.items() if len(recs) > records_per_sample]
        for i in torn:  # samples cut short: run again
            del by_index[i]
        for i in doubled:  # a sample written twice (an unlocked writer): keep its first copy
            by_index[i] = by_index[i][:records_per_sample]
        if torn or doubled:
            _rewrite(path, [r for i in by_index for r in by_index[i]])
    todo = [i for i in indices if i not in by_index]

    own_executor = executor is None
    if own_executor:
        executor = LocalExecutor()
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(
            total=len(indices),
            initial=len(indices) - len(todo),
            desc=desc,
            unit="sample",
            dynamic_ncols=True,
        )
    try:
        with ResultsWriter(path) as writer:
            for index, records in executor.imap_unordered(task, todo):
                records = [{"index": index, **r} for r in records]
                writer.append(records)
                by_index[index] = records
                if bar is not None:
                    bar.update(1)
    except KeyboardInterrupt:
        done = sum(1 for i in indices if i in by_index)
        raise SweepInterrupted(
            f"interrupted: {done} of {len(indices)} samples are saved in {path}; "
            "run the same command again to resume from there"
        ) from None
    finally:
        if bar is not None:
            bar.close()
        if own_executor:
            executor.close()

    ordered = [r for i in indices if i in by_index for r in by_index[i]]
    extra = [r for i in by_index if i not in wanted for r in by_index[i]]
    _rewrite(path, ordered + extra)
    return ordered


def _rewrite(path: Path, records: list[dict]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w") as fh:
        for r in records:
            fh.write(_dumps(r) + "\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
