"""Monte Carlo harness: many independent (experiment + identification) trials.

A trial ``trial(rng, index) -> dict`` draws everything random from ``rng`` (a
:class:`numpy.random.Generator`, no global state) and returns numbers or arrays
by name. Run ``i`` always gets child ``i`` of ``SeedSequence(seed)`` (as
``SeedSequence(seed).spawn(n_runs)``), so serial, joblib (loky) and dask results
are bitwise identical. A trial's exceptions are caught and retried; a dying
worker process (``os._exit``, segfault, OOM killer) only costs the runs in
flight, which are re-run in halves until the culprit is alone: only then is it
charged an attempt. Runs failing every attempt are listed in ``failures``.

Ctrl-C stops a study promptly, serial or parallel (pending work is cancelled and
the worker processes are ended), and raises :class:`KeyboardInterrupt` whose
``result`` attribute holds the finished runs as a result marked ``interrupted``
(also saved to ``checkpoint=`` if given). The interrupt keeps propagating rather
than returning the partial result, so a script that does not expect it stops as
Ctrl-C promises instead of computing its statistics over a fraction of the runs;
it stays a plain KeyboardInterrupt so an uncaught one still ends the process with
the SIGINT status (a shell loop around the script stops too). A caller that wants
the partial result catches it: ``except KeyboardInterrupt as stop: stop.result``.
"""

from __future__ import annotations

import difflib
import numbers
import os
import signal
import threading
import traceback
import warnings
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from .checks import as_flag
from .errors import DimensionError, InputError, InputTypeError, MonteCarloError
from .files import atomic_write, check_destination, json_text
from .montecarlo_files import FORMAT, load_fields

if TYPE_CHECKING:
    from distributed import Client

__all__ = ["MonteCarloResult", "run_monte_carlo"]

_OK, _FAILED, _BAD = "ok", "failed", "bad"
_META = ("n_runs", "seed_entropy", "seed_spawn_key", "failures", "interrupted")


def _entropy(value: Any) -> int | tuple[int, ...]:
    """A SeedSequence entropy as a JSON-friendly int or tuple of ints."""
    return int(value) if isinstance(value, numbers.Integral) else tuple(int(e) for e in value)


@dataclass(frozen=True, eq=False, repr=False)
class MonteCarloResult:
    """The successful runs of a Monte Carlo study, and the failed ones' errors.

    Attributes
    ----------
    runs : list of dict of str to numpy.ndarray
        Outputs of the successful runs, in run-index order.
    indices : numpy.ndarray of int64, shape (len(runs),)
        Run index of each entry of ``runs``.
    failures : dict of int to str
        Run index to the error text (traceback) of its last attempt.
    seed_entropy : int or tuple of int
        Entropy of the root ``SeedSequence``.
    n_runs : int
        Number of runs requested.
    seed_spawn_key : tuple of int
        Spawn key of the root ``SeedSequence`` (empty for an integer seed).
    interrupted : bool
        True if Ctrl-C stopped the study: runs neither in ``indices`` nor in
        ``failures`` were not finished.
    """

    runs: list[dict[str, np.ndarray]]
    indices: np.ndarray
    failures: dict[int, str]
    seed_entropy: int | tuple[int, ...]
    n_runs: int
    seed_spawn_key: tuple[int, ...] = ()
    interrupted: bool = False

    def __len__(self) -> int:
        """Number of successful runs."""
        return len(self.runs)

    def __repr__(self) -> str:
        stopped = ", interrupted=True" if self.interrupted else ""
        failed = [*self.failures]
        return f"MonteCarloResult(n_runs={self.n_runs}, ok={len(self)}, failed={failed}{stopped})"

    def stack(self, key: str) -> np.ndarray:
        """Stack one output over the successful runs.

        Parameters
        ----------
        key : str
            Name of the output, as returned by the trial.

        Returns
        -------
        numpy.ndarray, shape (len(self), ...)
            Row ``j`` is the output of run ``indices[j]``; shape (0,) if no run succeeded.
        """
        missing = [int(i) for i, run in zip(self.indices, self.runs, strict=True) if key not in run]
        if missing:
            raise InputError(
                f"key={key!r} is missing from runs {missing[:10]}; allowed: {[*self.runs[0]]}"
            )
        try:
            return np.stack([run[key] for run in self.runs]) if self.runs else np.empty((0,))
        except ValueError as exc:
            raise DimensionError(f"key={key!r}: runs return different shapes ({exc})") from exc

    def save(self, path: str | PathLike[str]) -> None:
        """Save to an NPZ file exactly at ``path`` (no suffix added, no pickle).

        Parameters
        ----------
        path : str or path-like
            File to write; metadata and failures are a JSON string inside it. An
            existing file is replaced atomically.
        """
        meta = {"format": FORMAT, "version": 1, "keys": [[*run] for run in self.runs]}
        meta |= {name: getattr(self, name) for name in _META}
        meta["failures"] = {str(k): v for k, v in self.failures.items()}
        arrays = {
            f"r{j}_{m}": v for j, run in enumerate(self.runs) for m, v in enumerate(run.values())
        }
        header = np.array(json_text(meta, path))
        atomic_write(path, lambda fh: np.savez(fh, meta=header, indices=self.indices, **arrays))

    @classmethod
    def load(cls, path: str | PathLike[str]) -> MonteCarloResult:
        """Load a file written by :meth:`save`, with ``allow_pickle=False``.

        Parameters
        ----------
        path : str or path-like
            The NPZ file.

        Returns
        -------
        MonteCarloResult
            Bitwise equal to the saved one.

        Raises
        ------
        InputError
            If the file is not an intact saved MonteCarloResult of a version this
            code reads (truncated, another kind of file, a missing field or run,
            indices that do not match the runs); the message names the file.
        FileNotFoundError
            If there is no such file.
        """
        return cls(**load_fields(Path(path)))


def _attempt(trial: Callable, seq: np.random.SeedSequence, index: int) -> tuple[int, str, Any]:
    """Run one trial where called; the trial's own exceptions become a status."""
    try:
        out = trial(np.random.default_rng(seq), index)
    except Exception:
        return index, _FAILED, traceback.format_exc()
    if not isinstance(out, Mapping):
        return index, _BAD, f"got {type(out).__name__} from run {index}"
    run = {}
    for key, value in out.items():
        try:
            run[key] = np.array(value)
        except ValueError as exc:
            return index, _BAD, f"run {index}, key {key!r}: {exc}"
        if not isinstance(key, str) or run[key].dtype.hasobject:
            return index, _BAD, f"run {index}, key {key!r}: value of type {type(value).__name__}"
    return index, _OK, run


def _worker_attempt(
    trial: Callable, seq: np.random.SeedSequence, index: int, parent: int
) -> tuple[int, str, Any]:
    """:func:`_attempt` in a worker process, which leaves Ctrl-C to the main process.

    A Ctrl-C in a terminal reaches every process of the group; a worker that died of
    it would look like a crash to be re-run. The main process (``parent``, whose own
    handler is never changed here) stops the workers.
    """
    if os.getpid() != parent and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return _attempt(trial, seq, index)


class _Ledger:
    """Bookkeeping of the attempts, results and failures of a study."""

    def __init__(self, retries: int, bar: tqdm) -> None:
        self.retries, self.bar = retries, bar
        self.runs: dict[int, dict[str, np.ndarray]] = {}
        self.failures: dict[int, str] = {}
        self.attempts: dict[int, int] = {}
        self.interrupted = False  # set by the SIGINT handler of the main process

    def record(self, index: int, status: str, payload: Any) -> bool:
        """Book one attempt of run ``index``; return True if it must be tried again."""
        if status == _BAD:
            raise InputTypeError(f"trial must return a mapping of str to numeric values; {payload}")
        if index in self.runs:
            return False
        if status == _OK:
            self.runs[index] = payload
        else:
            self.attempts[index] = self.attempts.get(index, 0) + 1
            if self.attempts[index] <= self.retries:
                return True
            self.failures[index] = payload
        self.bar.update()
        return False


def _run_joblib(trial, seqs, ledger: _Ledger, n_jobs: int, backend: str) -> None:
    from joblib import Parallel, delayed

    groups = deque([list(range(len(seqs)))])
    while groups:
        group = groups.popleft()
        pending, again = set(group), []
        parallel = Parallel(n_jobs=n_jobs, backend=backend, return_as="generator_unordered")
        try:
            for index, status, payload in parallel(
                delayed(_worker_attempt)(trial, seqs[i], i, os.getpid()) for i in group
            ):
                pending.discard(index)
                if ledger.record(index, status, payload):
                    again.append(index)
        except BrokenProcessPool as exc:  # a worker died: keep what is done
            if ledger.interrupted:
                raise KeyboardInterrupt from exc
            lost = sorted(pending)
            if len(lost) == 1:  # the culprit is known
                if ledger.record(lost[0], _FAILED, f"worker process died: {exc!r}"):
                    again.append(lost[0])
            else:
                groups.extend([lost[: len(lost) // 2], lost[len(lost) // 2 :]])
        if again:
            groups.append(sorted(again))


def _run_dask(trial, seqs, ledger: _Ledger, client: Client, retries: int) -> None:
    from distributed import as_completed

    def submit(i: int):
        return client.submit(_attempt, trial, seqs[i], i, pure=False, retries=retries)

    futures = {submit(i): i for i in range(len(seqs))}
    try:
        queue = as_completed(list(futures))
        for future in queue:
            index = futures.pop(future)
            if future.status == "finished":
                record = future.result()
            else:
                detail = repr(future.exception()) if future.status == "error" else future.status
                record = (index, _FAILED, f"dask task failed: {detail}")
            if ledger.record(*record):
                futures[new := submit(index)] = index
                queue.add(new)
    finally:
        if futures:
            client.cancel(list(futures))


def _integer(name: str, value: Any, allowed: str, ok: Callable[[int], bool]) -> None:
    if not isinstance(value, numbers.Integral) or isinstance(value, bool):
        raise InputTypeError(f"{name} must be an integer ({allowed}), got {value!r}")
    if not ok(int(value)):
        raise InputError(f"{name}={value!r} is not allowed: {name} must be {allowed}")


def _check_backend(backend: Any) -> None:
    from joblib.parallel import BACKENDS

    if not isinstance(backend, str):
        raise InputTypeError(f"backend must be a joblib backend name, got {backend!r}")
    if backend not in BACKENDS:
        close = difflib.get_close_matches(backend, list(BACKENDS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise InputError(
            f"backend={backend!r} is not a joblib backend{hint}; allowed: {[*BACKENDS]}"
        )


def _check_checkpoint(checkpoint: Any) -> Path | None:
    if checkpoint is None:
        return None
    if not isinstance(checkpoint, str | PathLike):
        raise InputTypeError(f"checkpoint must be a path or None, got {checkpoint!r}")
    return check_destination(checkpoint, "checkpoint")


@contextmanager
def _catching_interrupts(ledger: _Ledger) -> Iterator[None]:
    """Note a Ctrl-C in ``ledger`` before it raises, so a worker pool broken by the
    same Ctrl-C is not mistaken for a crash. Only the main thread receives signals;
    a handler other than Python's default one is left alone."""
    main = threading.current_thread() is threading.main_thread()
    if not main or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        ledger.interrupted = True
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _execute(trial, seqs, ledger: _Ledger, n_jobs: int, client, options: dict) -> None:
    """Every run, serially, with joblib or on dask; a Ctrl-C marks the ledger interrupted."""
    try:
        with _catching_interrupts(ledger):
            if client is not None:
                _run_dask(trial, seqs, ledger, client, options["retries"])
                return
            from joblib import effective_n_jobs

            if effective_n_jobs(n_jobs) > 1:
                _run_joblib(trial, seqs, ledger, n_jobs, options["backend"])
                return
            for i in range(len(seqs)):  # serially, in this process
                retry = True
                while retry:  # the ledger says whether run i gets another attempt
                    retry = ledger.record(*_attempt(trial, seqs[i], i))
    except KeyboardInterrupt:
        ledger.interrupted = True
    except BaseException:
        if not ledger.interrupted:
            raise
        # the worker pool died of the Ctrl-C (joblib may wrap it): keep the finished runs


def _interrupted(result: MonteCarloResult, checkpoint: Path | None) -> KeyboardInterrupt:
    where = ""
    if checkpoint is not None:
        result.save(checkpoint)
        where = f"; saved to {str(checkpoint)!r}"
    finished = len(result) + len(result.failures)
    stop = KeyboardInterrupt(
        f"Monte Carlo study interrupted after {finished} of {result.n_runs} runs "
        f"({len(result)} succeeded){where}; the exception's .result holds them"
    )
    stop.result = result  # type: ignore[attr-defined]
    return stop


def run_monte_carlo(
    trial: Callable[[np.random.Generator, int], Mapping[str, Any]],
    n_runs: int,
    *,
    seed: int | np.random.SeedSequence = 0,
    n_jobs: int | None = None,
    client: Client | None = None,
    progress: bool = True,
    retries: int = 2,
    backend: str = "loky",
    raise_on_failure: bool = False,
    checkpoint: str | PathLike[str] | None = None,
) -> MonteCarloResult:
    """Run ``trial`` ``n_runs`` times with independent, reproducible generators.

    Parameters
    ----------
    trial : callable ``trial(rng, index) -> dict``
        Draws everything random from ``rng`` (a :class:`numpy.random.Generator`)
        and returns a mapping of str to numbers or numeric arrays. For parallel
        runs it must be picklable: a module-level function (not a lambda, a
        closure, or, under dask, a ``__main__`` function) or a
        :func:`functools.partial` of one.
    n_runs : int
        Number of runs, >= 1.
    seed : int or numpy.random.SeedSequence, default 0
        Root seed; run ``i`` uses child ``i`` of ``SeedSequence(seed)``.
    n_jobs : int or None, default None
        joblib processes: None for all cores, negative as in joblib, 1 to run
        serially in this process (where a crash ends the caller). Not 0.
        Ignored when ``client`` is given.
    client : distributed.Client, optional
        Submit the runs to this dask cluster instead of local processes.
    progress : bool, default True
        Show a tqdm progress bar.
    retries : int, default 2
        Extra attempts, >= 0, for a run that raises or crashes its worker.
    backend : str, default "loky"
        joblib backend; only "loky" survives a dying worker.
    raise_on_failure : bool, default False
        If runs still fail, raise :class:`~casadi_oed.errors.MonteCarloError`
        (carrying the partial result) instead of warning. Either way all the
        other runs complete first.
    checkpoint : str or path-like, optional
        File where the finished runs are saved (:meth:`MonteCarloResult.save`) if
        the study is interrupted; its folder is checked before any run starts.

    Returns
    -------
    MonteCarloResult
        The successful runs in index order, and the failures.

    Raises
    ------
    InputError
        ``n_runs < 1``, ``retries < 0``, ``n_jobs == 0``, a negative seed, an
        unknown backend or a checkpoint that cannot be written.
    InputTypeError
        ``trial`` not callable or not returning a mapping of str to numeric
        values; arguments of the wrong type.
    MonteCarloError
        With ``raise_on_failure=True``, when runs failed every attempt.
    KeyboardInterrupt
        On Ctrl-C, after the pending runs are cancelled and the workers stopped;
        its ``result`` attribute is the :class:`MonteCarloResult` of the finished
        runs (``interrupted=True``).
    """
    if not callable(trial):
        raise InputTypeError(f"trial must be callable trial(rng, index), got {trial!r}")
    _integer("n_runs", n_runs, ">= 1", lambda v: v >= 1)
    _integer("retries", retries, ">= 0", lambda v: v >= 0)
    if n_jobs is not None:
        _integer("n_jobs", n_jobs, "None, >= 1, or negative as in joblib", lambda v: v != 0)
    if client is not None and not callable(getattr(client, "submit", None)):
        raise InputTypeError(f"client must be a distributed.Client, got {client!r}")
    _check_backend(backend)
    progress = as_flag(progress, "progress")
    raise_on_failure = as_flag(raise_on_failure, "raise_on_failure")
    checkpoint = _check_checkpoint(checkpoint)
    if not isinstance(seed, np.random.SeedSequence):
        _integer("seed", seed, ">= 0, or a numpy.random.SeedSequence", lambda v: v >= 0)
        seed = np.random.SeedSequence(int(seed))
    key = tuple(int(k) for k in seed.spawn_key)
    root, pool = seed.entropy, seed.pool_size
    seqs = [
        np.random.SeedSequence(root, spawn_key=(*key, i), pool_size=pool) for i in range(n_runs)
    ]
    n_jobs = -1 if n_jobs is None else int(n_jobs)
    options = {"retries": int(retries), "backend": backend}
    with tqdm(total=n_runs, disable=not progress, desc="Monte Carlo", unit="run") as bar:
        ledger = _Ledger(int(retries), bar)
        _execute(trial, seqs, ledger, n_jobs, client, options)
    order = sorted(ledger.runs)
    runs, failures = [ledger.runs[i] for i in order], dict(sorted(ledger.failures.items()))
    indices = np.array(order, dtype=np.int64)
    result = MonteCarloResult(
        runs, indices, failures, _entropy(root), int(n_runs), key, ledger.interrupted
    )
    if result.interrupted:
        raise _interrupted(result, checkpoint)
    if result.failures:
        first = next(iter(result.failures.values())).strip().splitlines()[-1]
        message = (
            f"{len(result.failures)} of {n_runs} Monte Carlo runs failed after {retries} "
            f"retries: runs {[*result.failures]}; last error of the first: {first}"
        )
        if raise_on_failure:
            raise MonteCarloError(message, result)
        warnings.warn(message, RuntimeWarning, stacklevel=2)
    return result
