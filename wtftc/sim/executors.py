"""Where the cases of a sweep run: in this process, a local pool, or Dask.

Every executor has one method, :meth:`run`, that takes a list of
:class:`~wtftc.sim.runner.Case` and yields :class:`~wtftc.sim.runner.CaseOutcome`
in completion order. The result of a case depends only on the case (its seed
is part of it), never on which worker ran it, so all executors give
bit-identical metrics.

- :class:`SerialExecutor`: in this process (``-j1``).
- :class:`LocalPoolExecutor`: a pool of long-lived worker processes
  (``spawn`` start method, so no state leaks from the parent). Each worker
  pins its BLAS/OpenMP threads to 1, ignores SIGINT (the parent handles
  Ctrl-C and stops the pool) and is warmed once: it imports the kernel and
  runs a few samples of every controller kind of the sweep, which loads the
  numba cache (compiling it the first time). If a worker dies (SIGKILL, out of
  memory), the pool is rebuilt and the unfinished cases are resubmitted; a
  case that kills its worker ``max_attempts`` times is reported as failed.
- :class:`DaskExecutor`: a ``distributed`` cluster given by its scheduler
  address (or a ``Client``). Optional extra: ``pip install wtftc[dask]``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from wtftc.sim.runner import Case, CaseOutcome, execute_case

__all__ = [
    "THREAD_ENV",
    "SerialExecutor",
    "LocalPoolExecutor",
    "DaskExecutor",
    "make_executor",
    "warm_cases",
    "inputs_together",
    "default_jobs",
    "capped_jobs",
]

#: Environment variables that pin BLAS / OpenMP / numba threads to 1 in workers.
THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "BLIS_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}

_WARM_DURATION = 0.05  # [s] of simulated time per controller kind when warming a worker


def default_jobs() -> int:
    """Default worker count: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def warm_cases(cases: Iterable[Case]) -> list[Case]:
    """One very short case per controller kind, to warm a worker's JIT."""
    seen: dict[int, Case] = {}
    for c in cases:
        if c.controller.kind not in seen:
            seen[c.controller.kind] = dataclasses.replace(c, duration=_WARM_DURATION, case_id="warmup")
    return list(seen.values())


def _pin_threads() -> None:
    os.environ.update(THREAD_ENV)
    try:  # pragma: no cover - optional
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except Exception:  # noqa: BLE001 - threadpoolctl is optional
        pass


def _warm(cases: list[Case]) -> int:
    """Run the warm-up cases; return this worker's pid."""
    for c in cases:
        execute_case(c)
    return os.getpid()


#: How often a worker checks that its parent is alive [s].
PARENT_POLL_S = 0.5


def _exit_with_parent(parent: int) -> None:
    """Make this worker exit when ``parent`` dies, however it dies (SIGKILL included).

    Two guards: ``PR_SET_PDEATHSIG`` (Linux; SIGKILL to this process when the
    parent thread that forked it exits) and a daemon thread that polls
    ``os.getppid()`` every :data:`PARENT_POLL_S` s and calls ``os._exit`` when it
    changes (the process was re-parented), which also works while the main
    thread is blocked writing a result into a pipe nobody reads.
    """
    import threading

    if os.getppid() != parent:  # the parent is already gone
        os._exit(1)
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        if os.getppid() != parent:  # race: the parent died before prctl
            os._exit(1)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass

    def watch() -> None:
        import time

        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="wtftc-parent-watch", daemon=True).start()


def _worker_init(cases: list[Case], parent: int | None = None) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # SIGTERM (from the parent's shutdown, a batch system): exit at once, no traceback
    signal.signal(signal.SIGTERM, lambda *_: os._exit(143))
    if parent is not None:
        _exit_with_parent(parent)
    _pin_threads()
    _warm(cases)


def _failed_outcome(case: Case, reason: str) -> CaseOutcome:
    from wtftc.metrics import METRIC_COLUMNS
    from wtftc.sim.runner import ROW_COLUMNS

    row = {k: None for k in ROW_COLUMNS}
    row.update({k: math.nan for k in METRIC_COLUMNS})
    row.update(
        case_id=case.case_id,
        study=case.study,
        scenario=case.scenario_name,
        controller=case.controller_name,
        controller_type=case.controller_type,
        seed_index=case.seed_index,
        seed=str(case.seed),
        status="failed",
        reason=reason,
        duration=case.duration,
        wall_time=math.nan,
        kernel_time=math.nan,
        config_hash=case.config_hash,
        root_entropy=str(case.root_entropy),
    )
    return CaseOutcome(case.case_id, row, b"")


class SerialExecutor:
    """Run every case in this process, one after the other."""

    name = "serial"
    jobs = 1

    def run(self, cases: list[Case]) -> Iterator[CaseOutcome]:
        for c in cases:
            yield execute_case(c)

    def close(self) -> None:
        """Nothing to release."""


def inputs_together(cases: list[Case]) -> list[Case]:
    """The cases with the same wind and noise (wind model, seed and duration) back to back.

    The groups come in the order of their first case, and each keeps the plan order, so a pool
    worker mostly runs cases whose wind and noise it keeps from the one before
    (:func:`wtftc.sim.kernel._wind_and_noise`; every controller and air content of a seed shares
    them). Only the order of submission changes: results never depend on it.
    """
    keys = [(c.scenario.wind.model_dump_json(), c.seed, c.duration) for c in cases]
    first: dict[tuple, int] = {}
    for i, k in enumerate(keys):
        first.setdefault(k, i)
    order = sorted(range(len(cases)), key=lambda i: first[keys[i]])
    return [cases[i] for i in order]


class LocalPoolExecutor:
    """A pool of ``jobs`` long-lived, warmed worker processes on this machine.

    Parameters
    ----------
    jobs : int
        Number of worker processes.
    max_attempts : int
        How often a case may be (re)submitted after its worker died.
    """

    name = "local"

    def __init__(self, jobs: int, *, max_attempts: int = 2):
        if jobs < 1:
            raise ValueError("jobs must be >= 1")
        self.jobs = int(jobs)
        self.max_attempts = int(max_attempts)
        self._pool: ProcessPoolExecutor | None = None
        self._warm: list[Case] = []

    def _start(self) -> ProcessPoolExecutor:
        import multiprocessing as mp

        saved = {k: os.environ.get(k) for k in THREAD_ENV}
        os.environ.update(THREAD_ENV)  # inherited by the spawned workers
        try:
            pool = ProcessPoolExecutor(
                max_workers=self.jobs,
                mp_context=mp.get_context("spawn"),
                initializer=_worker_init,
                initargs=(self._warm, os.getpid()),
            )
            # start every worker now, so all warm up in parallel
            for f in [pool.submit(os.getpid) for _ in range(self.jobs)]:
                f.result()
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        return pool

    def worker_pids(self) -> list[int]:
        """Pids of the live worker processes (for tests and diagnostics)."""
        if self._pool is None:
            return []
        return [p.pid for p in getattr(self._pool, "_processes", {}).values() if p.is_alive()]

    def run(self, cases: list[Case]) -> Iterator[CaseOutcome]:
        if not cases:
            return
        if len(cases) == 1:  # one case: a pool would only add its start-up time
            yield execute_case(cases[0])
            return
        self._warm = warm_cases(cases)
        attempts = {c.case_id: 0 for c in cases}
        pending: list[Case] = inputs_together(cases)
        try:
            while pending:
                if self._pool is None:
                    self._pool = self._start()
                futures: dict[Future, Case] = {}
                for c in pending:
                    attempts[c.case_id] += 1
                    futures[self._pool.submit(execute_case, c)] = c
                pending = []
                broken = False
                not_done = set(futures)
                while not_done:
                    done, not_done = wait(not_done, return_when=FIRST_COMPLETED)
                    for f in done:
                        c = futures[f]
                        try:
                            yield f.result()
                        except BrokenProcessPool:
                            broken = True
                            if attempts[c.case_id] < self.max_attempts:
                                pending.append(c)
                            else:
                                yield _failed_outcome(c, "worker process died (killed or crashed)")
                        except Exception as exc:  # noqa: BLE001 - e.g. unpicklable result
                            yield _failed_outcome(c, f"{type(exc).__name__}: {exc}")
                if broken:
                    self._kill_pool()
                    order = {c.case_id: i for i, c in enumerate(cases)}
                    pending.sort(key=lambda c: order[c.case_id])
        except BaseException:
            self._kill_pool()
            raise

    def _kill_pool(self) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # only our own workers, by pid
            if p.is_alive():
                p.kill()
        for p in procs:
            p.join(timeout=5)

    def close(self) -> None:
        """Stop the workers."""
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    def abort(self) -> None:
        """Kill the workers now (after an interrupt: never wait for the cases in flight)."""
        self._kill_pool()


def check_scheduler_address(scheduler) -> None:
    """Raise ConfigError unless ``scheduler`` looks like ``tcp://HOST:PORT``."""
    import re

    from wtftc.errors import ConfigError

    if not isinstance(scheduler, str) or not re.match(r"^[a-z][a-z0-9+]*://[^\s/:]+:\d{1,5}$", scheduler):
        raise ConfigError([f"--scheduler: not a scheduler address (got {scheduler!r}; expected tcp://HOST:PORT)"])


class DaskExecutor:
    """Run the cases on a Dask ``distributed`` cluster.

    Parameters
    ----------
    scheduler : str or distributed.Client
        Scheduler address (``tcp://host:8786``) or an existing client.
    """

    name = "dask"

    def __init__(self, scheduler):
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - depends on the install
            from wtftc.errors import WtftcError

            raise WtftcError(
                "the Dask executor needs the optional extra: pip install 'wtftc[dask]'"
            ) from exc
        if isinstance(scheduler, Client):
            self._client, self._own = scheduler, False
        else:
            if not scheduler:
                from wtftc.errors import ConfigError

                raise ConfigError(["--scheduler: the Dask executor needs a scheduler address (tcp://HOST:PORT)"])
            from wtftc.errors import UsageError

            check_scheduler_address(scheduler)
            try:
                self._client, self._own = Client(scheduler, timeout="30s"), True
            except (OSError, TimeoutError, ValueError) as exc:
                raise UsageError(f"--scheduler: cannot connect to {scheduler} ({exc})") from None
        self.jobs = sum(self._client.nthreads().values()) or 1

    def run(self, cases: list[Case]) -> Iterator[CaseOutcome]:
        from distributed import as_completed

        if not cases:
            return
        self._client.run(_pin_threads)
        self._client.run(_warm, warm_cases(cases))
        futures = self._client.map(execute_case, cases, key=[f"wtftc-{c.case_id}-{c.config_hash}" for c in cases], pure=False)
        index = {f.key: c for f, c in zip(futures, cases, strict=True)}
        try:
            for f in as_completed(futures):
                try:
                    yield f.result()
                except Exception as exc:  # noqa: BLE001 - worker lost, etc.
                    yield _failed_outcome(index[f.key], f"{type(exc).__name__}: {exc}")
        except BaseException:
            self._client.cancel(futures)
            raise

    def close(self) -> None:
        """Close the client if this executor opened it."""
        if self._own:
            self._client.close()


def capped_jobs(requested: int | None, n_cases: int) -> tuple[int, str | None]:
    """Worker count for ``n_cases`` cases: ``requested`` (default: the CPUs), at most the
    number of cases and the CPUs this process may use. Returns (jobs, why capped or None)."""
    cpus = default_jobs()
    want = cpus if requested is None else int(requested)
    n = max(1, min(want, max(1, int(n_cases)), cpus))
    if requested is not None and n < want:
        limits = []
        if n == max(1, int(n_cases)):
            limits.append(f"{n_cases} case(s) to run")
        if n == cpus:
            limits.append(f"{cpus} CPU(s) available")
        return n, f"-j {want} capped to {n} ({' and '.join(limits)})"
    return n, None


def make_executor(kind: str = "local", *, jobs: int | None = None, scheduler=None):
    """Executor by name: ``local`` (``jobs`` workers; 1 means in-process) or ``dask``.

    The caller caps ``jobs`` (:func:`capped_jobs`)."""
    if kind == "dask":
        return DaskExecutor(scheduler)
    if kind != "local":
        from wtftc.errors import ConfigError

        raise ConfigError([f"--executor: unknown executor '{kind}' (expected local or dask)"])
    n = default_jobs() if jobs is None else int(jobs)
    if n <= 1:
        return SerialExecutor()
    return LocalPoolExecutor(n)
