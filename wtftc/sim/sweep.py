"""Sweeps: a study's controllers x scenarios x seeds, resumable and deterministic.

:func:`plan_sweep` expands a resolved :class:`wtftc.config.Study` (or explicit
lists of scenarios and controllers) into :class:`~wtftc.sim.runner.Case`
objects: configs resolved, controllers built once per (controller, scenario),
seeds derived from the root entropy and the case identity, config hashes
computed. :func:`run_sweep` then

1. checks every case's completion record in ``<out>/cases/`` (a case whose
   record is missing, whose config hash differs -- *stale* -- or whose HDF5
   does not match its recorded SHA-256 -- *corrupt* -- is run again; a finished
   case is skipped);
2. with ``reuse``, takes the unfinished cases that another study's folder
   beside it holds with the same config hash (same inputs, same model code:
   the same numbers) instead of running them (:func:`reuse_sources`);
3. runs the rest on an executor (:mod:`wtftc.sim.executors`), storing each
   finished case atomically as it arrives (so an interrupted sweep loses at
   most the cases in flight);
4. keeps ``metrics.csv`` equal to the finished cases of the folder: it is
   rewritten (atomically) at the start, after every stored case and at the
   end, with one row per finished case -- this plan's in plan order, then
   any other finished case of the folder (an earlier ad-hoc run) by case id
   -- so a kill at any moment leaves it true;
5. merges ``resolved_config.yaml`` (every config resolved, the root entropy,
   the versions, one entry per case) by case: a later run of the same study
   adds its cases, a run of *another* study into the same folder is refused.

One folder, one sweep: ``<out>/.wtftc-sweep.lock`` is held (``flock``, freed
by the kernel when the holder dies, even by SIGKILL) for the whole run; a
second sweep into the folder is refused with the holder's PID. A sweep whose
cases cannot fit in memory is refused before it starts
(:func:`check_resources`).

Progress goes to an optional callback (:class:`SweepProgress`); the library
never prints.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wtftc.params import Scenario, Turbine
from wtftc.sim.runner import (
    ROW_COLUMNS,
    Case,
    CaseOutcome,
    _atomic_write,
    _ordered,
    _same,
    _unjson,
    execute_row_base,
    load_completed,
    load_completed_series,
    make_case,
    store_outcome,
)

__all__ = [
    "SweepPlan",
    "SweepProgress",
    "SweepSummary",
    "plan_sweep",
    "plan_from_config",
    "run_sweep",
    "write_metrics_csv",
    "folder_lock",
    "check_resources",
    "estimate_case_bytes",
    "finished_rows",
    "reuse_sources",
    "reuse_outcome",
    "REUSABLE_STATUSES",
    "folder_status",
    "MAX_DURATION_S",
]

#: Longest simulated time of one case [s] (the same bound as a study's ``duration``).
MAX_DURATION_S = 1e6
LOCK_NAME = ".wtftc-sweep.lock"


@dataclass
class SweepPlan:
    """The cases of a study and where they go."""

    study: str
    out_dir: Path
    cases: list[Case]
    root_entropy: int
    turbine: Turbine
    scenarios: dict[str, Scenario]
    controllers: dict[str, Any]
    seeds: int
    duration: float
    extra: dict = field(default_factory=dict)

    @property
    def cases_dir(self) -> Path:
        """Folder of the per-case files."""
        return self.out_dir / "cases"


@dataclass(frozen=True)
class SweepProgress:
    """One progress report (sent after every finished or skipped case)."""

    total: int
    done: int  # finished now or earlier (skipped)
    skipped: int  # already finished before this run
    failed: int
    diverged: int
    elapsed: float  # [s] since the sweep started
    case_id: str | None = None
    status: str | None = None  # status of case_id ("ok", "diverged", "failed", "skipped", "reused")
    message: str | None = None  # e.g. "3 stale cases will be re-run"

    @property
    def eta(self) -> float:
        """Estimated remaining time [s] from the rate of this run's cases (nan if unknown)."""
        ran = self.done - self.skipped
        left = self.total - self.done
        if ran <= 0 or self.elapsed <= 0:
            return math.nan
        return left * self.elapsed / ran


@dataclass
class SweepSummary:
    """What a sweep did."""

    rows: list[dict]
    total: int
    ran: int
    skipped: int
    failed: int
    diverged: int
    rerun_reasons: dict[str, str]
    wall_time: float
    metrics_csv: Path
    interrupted: bool = False
    reused_from: dict[str, str] = field(default_factory=dict)  # case id -> source folder (:func:`reuse_outcome`)

    @property
    def reused(self) -> int:
        """Cases taken from another study's folder (:func:`reuse_outcome`), not counted in ``ran``."""
        return len(self.reused_from)


def _expand_wind_levels(scenarios: dict[str, Scenario], levels: list[float] | None) -> dict[str, Scenario]:
    if not levels:
        return scenarios
    out = {}
    for name, sc in scenarios.items():
        for v in levels:
            mean = sc.wind.mean.model_copy(update={"kind": "constant", "speed": float(v)})
            wind = sc.wind.model_copy(update={"mean": mean})
            label = f"{name}@{v:g}"
            out[label] = sc.model_copy(update={"wind": wind, "name": label})
    return out


def plan_sweep(
    *,
    study: str,
    turbine: Turbine,
    scenarios: dict[str, Scenario],
    controllers: dict[str, Any],
    seeds: int,
    root_entropy: int,
    duration: float | None,
    out_dir: Path,
    root: Path,
    wind_levels: list[float] | None = None,
    decimation: int = 10,
) -> SweepPlan:
    """Expand controllers x scenarios (x wind levels) x seeds into cases.

    Parameters
    ----------
    study : str
        Study name (recorded in every row).
    turbine : wtftc.params.Turbine
    scenarios : dict of str to Scenario
    controllers : dict of str to controller config
    seeds : int
        Seeds per (scenario, controller) [-].
    root_entropy : int
        Root of the seed sequence (recorded with the results).
    duration : float or None
        Simulated time [s]; None: each scenario's own duration.
    out_dir : pathlib.Path
        ``results/<study>``.
    root : pathlib.Path
        The results root: LPV controllers come from ``root/results/controllers/``
        (:func:`wtftc.sim.factory.build_controller`).
    wind_levels : list of float, optional
        Constant mean winds [m/s]; each scenario is run at each (case names
        ``<scenario>@<v>``).
    """
    from wtftc.sim.factory import build_controller

    if seeds < 1:
        raise ValueError("seeds must be >= 1")
    scen = _expand_wind_levels(dict(scenarios), wind_levels)
    cases: list[Case] = []
    for sname, sc in scen.items():
        for cname, cfg in controllers.items():
            spec = build_controller(cfg, turbine, sc, root=root)
            if spec.name != cname:
                import dataclasses

                spec = dataclasses.replace(spec, name=cname)
            for k in range(int(seeds)):
                cases.append(
                    make_case(
                        study=study,
                        turbine=turbine,
                        scenario=sc,
                        controller_cfg=cfg,
                        spec=spec,
                        seed_index=k,
                        root_entropy=root_entropy,
                        duration=sc.duration if duration is None else float(duration),
                        decimation=decimation,
                        scenario_name=sname,
                    )
                )
    ids = [c.case_id for c in cases]
    if len(set(ids)) != len(ids):
        raise ValueError("two cases of the study have the same identity (duplicate names?)")
    return SweepPlan(
        study=study,
        out_dir=Path(out_dir),
        cases=cases,
        root_entropy=int(root_entropy),
        turbine=turbine,
        scenarios=scen,
        controllers=dict(controllers),
        seeds=int(seeds),
        duration=math.nan if duration is None else float(duration),
        extra={"wind_levels": list(wind_levels or [])},
    )


def _csv_key(rows: list[dict]) -> str:
    """Content key of the rows, the columns and the pandas release that writes them (``metrics.csv``'s key)."""
    import json
    from importlib.metadata import version

    from wtftc._store import content_key

    return content_key(json.dumps(list(ROW_COLUMNS)), version("pandas"), json.dumps(rows, default=str, allow_nan=True))


def write_metrics_csv(rows: list[dict], path: Path) -> Path:
    """Write rows (columns :data:`~wtftc.sim.runner.ROW_COLUMNS`) atomically as CSV.

    A sidecar ``.<name>.key`` holds the digest of the rows (:func:`_csv_key`) and of the bytes
    written. When both still match, the file already holds exactly these rows and is left as it
    is: a re-run with every case stored then needs no pandas (issue 17). Anything else (no
    sidecar, other rows, an edited or truncated CSV) writes the file again.
    """
    from wtftc._store import content_key

    path = Path(path)
    side = path.with_name(f".{path.name}.key")
    key = _csv_key(rows)
    try:
        k_rows, k_csv = side.read_text().split()
        if k_rows == key and k_csv == content_key(data=path.read_bytes()):
            return path
    except (OSError, ValueError):
        pass
    import pandas as pd

    data = pd.DataFrame(rows, columns=list(ROW_COLUMNS)).to_csv(index=False, float_format="%.17g").encode()
    _atomic_write(path, data)
    _atomic_write(side, f"{key} {content_key(data=data)}\n".encode())
    return path


def _resolved_doc(plan: SweepPlan) -> dict:
    from wtftc import __version__
    from wtftc._jit import source_hash

    def dump(obj):
        return obj.model_dump(mode="json") if hasattr(obj, "model_dump") else obj

    return {
        "study": plan.study,
        "root_entropy": str(plan.root_entropy),
        "seeds": plan.seeds,
        "duration_s": None if math.isnan(plan.duration) else plan.duration,
        "wind_levels_m_s": plan.extra.get("wind_levels", []),
        "seed_derivation": "SeedSequence(root_entropy, spawn_key=(seed_index, sha256(wind)[0:4], sha256(wind)[4:8]))",
        "package_version": __version__,
        "code_hash": source_hash(),
        "turbine": dump(plan.turbine),
        "scenarios": {k: dump(v) for k, v in plan.scenarios.items()},
        "controllers": {k: dump(v) for k, v in plan.controllers.items()},
        "cases": [
            {"case_id": c.case_id, "scenario": c.scenario_name, "controller": c.controller_name,
             "seed_index": c.seed_index, "duration_s": c.duration, "seed": str(c.seed),
             "config_hash": c.config_hash}
            for c in plan.cases
        ],
    }


def read_resolved_config(folder: Path) -> dict | None:
    """The folder's ``resolved_config.yaml``, or None when there is none.

    Raises
    ------
    UsageError
        The file exists but is not a mapping written by wtftc.
    """
    import yaml

    from wtftc.errors import UsageError

    path = Path(folder) / "resolved_config.yaml"
    if not path.exists():
        return None
    try:
        doc = yaml.load(path.read_text(encoding="utf-8"), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except (yaml.YAMLError, UnicodeDecodeError, OSError) as exc:
        raise UsageError(f"{path}: not readable as a results description ({type(exc).__name__}); "
                         "move it away or use another --out") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("cases", []), list) or "study" not in doc:
        raise UsageError(f"{path}:1: not a wtftc resolved_config.yaml (expected keys study, cases, ...); "
                         "move it away or use another --out")
    return doc


def write_resolved_config(plan: SweepPlan) -> Path:
    """``resolved_config.yaml``: every config resolved, the root entropy, versions, the cases.

    Merged by case with the folder's existing file: the cases of earlier runs of
    the same study stay (an ad-hoc ``results/simulate`` keeps every run's
    cases); this plan's entries replace those of the same case id.

    Raises
    ------
    UsageError
        The folder holds the results of another study (never rewritten).
    """
    import yaml

    from wtftc.errors import UsageError

    path = plan.out_dir / "resolved_config.yaml"
    doc = _resolved_doc(plan)
    old = read_resolved_config(plan.out_dir)
    if old is not None:
        if str(old.get("study")) != plan.study:
            raise UsageError(
                f"{plan.out_dir}: holds the results of study '{old.get('study')}' (resolved_config.yaml), "
                f"this run is '{plan.study}'; use another --out (nothing was changed)"
            )
        mine = {c["case_id"] for c in doc["cases"]}
        kept = [c for c in old.get("cases") or [] if isinstance(c, dict) and c.get("case_id") not in mine]
        doc["cases"] = kept + doc["cases"]
        for key in ("scenarios", "controllers"):
            merged = dict(old.get(key) or {})
            merged.update(doc[key])
            doc[key] = merged
    # libyaml's dumper when PyYAML has it: the same text (checked on table1's), several times faster
    _atomic_write(path, yaml.dump(doc, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False).encode())
    return path


@contextmanager
def folder_lock(folder: Path) -> Iterator[Path]:
    """Hold ``<folder>/.wtftc-sweep.lock`` (one sweep per folder).

    The lock is an ``flock`` on the file, so the kernel releases it when the
    holder exits in any way (SIGKILL included): it never goes stale. The file
    holds the holder's PID and command line for the message.

    Raises
    ------
    UsageError
        Another process holds the folder (its PID named).
    """
    import fcntl
    import sys

    from wtftc.errors import UsageError

    folder = Path(folder)
    try:
        if folder.exists() and not folder.is_dir():
            raise FileExistsError(17, "exists and is not a folder", str(folder))
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / LOCK_NAME
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise UsageError(f"--out: {folder}: cannot use as the output folder "
                         f"({exc.strerror or exc}; expected a folder you can write)") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.pread(fd, 4096, 0).decode(errors="replace").strip() or "unknown"
            except OSError:
                holder = "unknown"
            raise UsageError(
                f"{folder}: another sweep is writing into this folder (holder: pid {holder}); "
                "wait for it to finish, or use another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()} ({' '.join(sys.argv)[:200]})\n".encode(), 0)
        try:
            yield path
        finally:
            try:
                os.ftruncate(fd, 0)
            except OSError:
                pass
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def estimate_case_bytes(duration: float, sample_time: float, decimation: int) -> float:
    """Peak memory of one case [bytes], from its duration [s], sample time [s] and decimation [-].

    Measured (tracemalloc, nominal7, reference controller): about 85 bytes per
    control sample at full rate (wind, noise, fault timeline) plus 210 per
    stored sample (the outputs, the result, the HDF5 bytes), on top of ~6 MB;
    a factor 1.5 covers the controllers with more state.
    """
    n = float(duration) / float(sample_time)
    return 1.5 * (n * (85.0 + 210.0 / max(1, int(decimation)))) + 6e6


def available_memory() -> float:
    """Memory this machine can give [bytes]: MemAvailable (Linux), else the physical size."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:  # pragma: no cover - not Linux
        pass
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return math.inf


def check_resources(plan: SweepPlan, workers: int = 1, *, memory: float | None = None) -> None:
    """Refuse up front a sweep whose cases cannot fit in memory.

    ``workers`` cases run at once; each needs :func:`estimate_case_bytes`, and each process
    running them may also keep up to :data:`wtftc.sim.kernel.INPUTS_KEPT_BYTES` of wind and noise.

    Raises
    ------
    ConfigError
        ``duration: ...`` with the estimate and the longest duration that fits.
    """
    from wtftc.errors import ConfigError
    from wtftc.sim.kernel import INPUTS_KEPT_BYTES

    if not plan.cases:
        return
    mem = available_memory() if memory is None else float(memory)
    ts = plan.turbine.measurement.sample_time
    worst = max(plan.cases, key=lambda c: c.duration)
    at_once = max(1, min(int(workers), len(plan.cases)))
    need = (estimate_case_bytes(worst.duration, ts, worst.decimation) + INPUTS_KEPT_BYTES) * at_once
    if need > 0.8 * mem:
        per_s = (estimate_case_bytes(1000.0, ts, worst.decimation) - estimate_case_bytes(0.0, ts, worst.decimation)) / 1000.0
        fits = max(0.0, (0.8 * mem / at_once - 6e6 - INPUTS_KEPT_BYTES) / per_s)
        raise ConfigError([
            f"duration: case '{worst.case_id}' ({worst.duration:g} s, decimation {worst.decimation}) needs about "
            f"{need / 2**30:.3g} GiB with {at_once} at once, {mem / 2**30:.3g} GiB available "
            f"(limit: at most {fits:.4g} s per case at this decimation and worker count; "
            "use a shorter --duration, fewer -j, or a larger decimation)"
        ])


def finished_rows(cases_dir: Path, skip: set[str] | None = None) -> dict[str, dict]:
    """Rows of every finished case in ``cases_dir`` (each checked by :func:`load_completed`)."""
    out: dict[str, dict] = {}
    cases_dir = Path(cases_dir)
    if not cases_dir.is_dir():
        return out
    for rec in sorted(cases_dir.glob("*.done.json")):
        cid = rec.name[: -len(".done.json")]
        if skip and cid in skip:
            continue
        row, _ = load_completed(cases_dir, cid)
        if row is not None:
            out[cid] = row
    return out


@dataclass(frozen=True)
class FolderStatus:
    """What a results folder holds, checked against its records."""

    planned: list[str]  # case ids of resolved_config.yaml (every run into the folder)
    finished: dict[str, dict]  # case id -> row, every valid completion record
    missing: list[str]  # planned, no valid record
    failed: list[str]  # planned, recorded as failed
    csv_in_sync: bool  # metrics.csv holds exactly the finished rows

    @property
    def complete(self) -> bool:
        """Every planned case finished and none failed."""
        return not self.missing and not self.failed


def folder_status(folder: Path) -> FolderStatus:
    """Compare a folder's plan (``resolved_config.yaml``), records and ``metrics.csv``."""
    import pandas as pd

    folder = Path(folder)
    doc = read_resolved_config(folder) or {}
    planned = [str(c.get("case_id")) for c in doc.get("cases") or [] if isinstance(c, dict)]
    fin = finished_rows(folder / "cases")
    missing = [c for c in planned if c not in fin]
    failed = [c for c in planned if c in fin and fin[c].get("status") == "failed"]
    in_sync = False
    csv = folder / "metrics.csv"
    if csv.exists():
        try:
            df = pd.read_csv(csv, dtype=str, keep_default_na=False)
            in_sync = "case_id" in df.columns and sorted(df.case_id) == sorted(fin)
        except Exception:  # noqa: BLE001 - unreadable: not in sync
            in_sync = False
    return FolderStatus(planned, fin, missing, failed, in_sync)


def rewrite_metrics_csv(folder: Path, order: list[str] | None = None) -> Path:
    """Rebuild ``metrics.csv`` from the folder's finished cases (``order`` first, then by id)."""
    fin = finished_rows(Path(folder) / "cases")
    ids = [c for c in (order or []) if c in fin] + sorted(c for c in fin if c not in set(order or []))
    return write_metrics_csv([fin[c] for c in ids], Path(folder) / "metrics.csv")


def run_sweep(
    plan: SweepPlan,
    executor=None,
    *,
    progress: Callable[[SweepProgress], None] | None = None,
    retry_failed: bool = True,
    reuse: bool = False,
) -> SweepSummary:
    """Run the unfinished cases of ``plan`` and write the study's outputs.

    Parameters
    ----------
    plan : SweepPlan
    executor : optional
        From :func:`wtftc.sim.executors.make_executor` (default: in-process).
    progress : callable, optional
        Called with a :class:`SweepProgress` after every case.
    retry_failed : bool
        Re-run cases whose stored status is ``failed`` (an exception or a
        killed worker; diverged runs are results and are kept).
    reuse : bool
        Before running, take every unfinished case that *another study* has
        finished with the same config hash from that study's folder, a sibling
        of ``plan.out_dir`` (:func:`reuse_sources`, :func:`reuse_outcome`):
        the same inputs and model code give the same numbers, so it is copied
        instead of run again. ``make table1``'s studies share 71 of their 223
        cases. ``wtftc simulate`` and :func:`wtftc.run_study` do this unless
        told not to (``--no-reuse``, ``reuse=False``).

    Raises
    ------
    KeyboardInterrupt
        Passed on after the finished cases are stored (``metrics.csv`` is then
        written for the finished cases only, with ``interrupted`` noted).
    """
    from wtftc.sim.executors import SerialExecutor

    ex = executor if executor is not None else SerialExecutor()
    check_resources(plan, getattr(ex, "jobs", 1))
    try:
        with folder_lock(plan.out_dir):
            return _run_locked(plan, ex, progress=progress, retry_failed=retry_failed, reuse=reuse)
    finally:
        if executor is None:
            ex.close()


#: Statuses of a finished case that another study may take over (:func:`reuse_outcome`);
#: a failed case never is (it is re-run).
REUSABLE_STATUSES = ("ok", "diverged")

#: Row fields that must agree between a case and the finished case it takes over.
_REUSE_IDENTITY = ("case_id", "scenario", "controller", "seed_index", "seed", "duration", "config_hash")


def reuse_outcome(case: Case, source_cases_dir: Path) -> CaseOutcome | None:
    """The finished case of *another study* with this case's config hash, as this case's outcome.

    The config hash covers everything that determines a case's numbers
    (:func:`wtftc.sim.runner.config_hash`: the resolved configs, the controller's numbers,
    the seed, the duration, the decimation and the model sources) and the runs are
    deterministic, so running the case again would give the same series and metrics. The
    source must pass every check of :func:`~wtftc.sim.runner.load_completed` against this
    case's hash (the bytes copied are the bytes checked), carry a status of :data:`REUSABLE_STATUSES`, agree on the case's identity,
    and belong to another study: a folder of the *same* study is a copy (one being compared
    with a fresh run, say) and is never taken from. The HDF5 keeps its series and
    attributes except two root attributes: ``study`` (this case's) and ``reused_from``
    (the source folder's name). The row keeps the source's numbers, including the
    ``wall_time`` and ``kernel_time`` of the run that computed them. None when there is
    no such case.
    """
    src = Path(source_cases_dir)
    row, _, data = load_completed_series(src, case.case_id, case.config_hash)  # data: the bytes it checked
    if row is None or not data or row.get("status") not in REUSABLE_STATUSES or str(row.get("study")) == case.study:
        return None
    want = execute_row_base(case)
    if any(not _same(row.get(k), want[k]) for k in _REUSE_IDENTITY):
        return None
    row = dict(row, study=case.study)
    return CaseOutcome(case.case_id, _ordered(row), _restamp(data, study=case.study, reused_from=src.parent.name))


def _restamp(data: bytes, **attrs: str) -> bytes:
    """The HDF5 file ``data`` with the given root attributes set (everything else as it was)."""
    import io

    import h5py

    buf = io.BytesIO(data)
    with h5py.File(buf, "r+") as f:
        for k, v in attrs.items():
            f.attrs[k] = v
    return buf.getvalue()


def reuse_sources(out_dir: Path) -> list[Path]:
    """The ``cases`` folders a sweep into ``out_dir`` may take finished cases from: those of
    the other folders beside it (``results/<study>`` beside ``results/<other study>``), by name."""
    out_dir = Path(out_dir).resolve()
    parent = out_dir.parent
    if not parent.is_dir():
        return []
    found = []
    for d in sorted(parent.iterdir()):
        try:
            if d.is_dir() and d.resolve() != out_dir and (d / "cases").is_dir():
                found.append(d / "cases")
        except OSError:  # an unreadable entry is no source
            continue
    return found


def _run_locked(plan: SweepPlan, ex, *, progress, retry_failed: bool, reuse: bool = False) -> SweepSummary:
    t0 = time.perf_counter()
    plan.cases_dir.mkdir(parents=True, exist_ok=True)
    write_resolved_config(plan)
    rows: dict[str, dict] = {}
    todo: list[Case] = []
    reasons: dict[str, str] = {}
    for c in plan.cases:
        row, why = load_completed(plan.cases_dir, c.case_id, c.config_hash)
        if row is not None and not (retry_failed and row.get("status") == "failed"):
            rows[c.case_id] = row
        else:
            todo.append(c)
            if why != "missing":
                reasons[c.case_id] = why if row is None else "failed before"
    # other finished cases of the folder (earlier runs): kept in metrics.csv; no other
    # sweep can add any while we hold the folder's lock
    mine = {c.case_id for c in plan.cases}
    others = finished_rows(plan.cases_dir, skip=mine)
    for c in todo:  # a case to re-run is not finished (until it is stored again)
        rows.pop(c.case_id, None)
    skipped = len(rows)
    counts = {"failed": 0, "diverged": 0}
    for r in rows.values():
        if r.get("status") in counts:
            counts[r["status"]] += 1

    def ordered() -> list[dict]:
        return [rows[c.case_id] for c in plan.cases if c.case_id in rows] + [others[k] for k in sorted(others)]

    def sync_csv() -> Path:
        return write_metrics_csv(ordered(), plan.out_dir / "metrics.csv")

    def report(case_id=None, status=None, message=None):
        if progress is not None:
            progress(
                SweepProgress(
                    total=len(plan.cases),
                    done=len(rows),
                    skipped=skipped,
                    failed=counts["failed"],
                    diverged=counts["diverged"],
                    elapsed=time.perf_counter() - t0,
                    case_id=case_id,
                    status=status,
                    message=message,
                )
            )

    # a stale metrics.csv (a killed run, a hand edit) is corrected before anything runs
    csv = sync_csv()
    msg = f"{skipped} of {len(plan.cases)} cases already finished"
    if reasons:
        kinds: dict[str, int] = {}
        for w in reasons.values():
            kinds[w] = kinds.get(w, 0) + 1
        msg += "; re-running " + ", ".join(f"{n} {w}" for w, n in sorted(kinds.items()))
    if others:
        msg += f"; the folder also holds {len(others)} finished case(s) of earlier runs (kept)"
    report(message=msg)
    interrupted = False
    reused_from: dict[str, str] = {}
    try:
        if reuse and todo:
            sources = reuse_sources(plan.out_dir)
            left = []
            for c in todo:
                outcome, src = None, None
                for src in sources:
                    outcome = reuse_outcome(c, src)
                    if outcome is not None:
                        break
                if outcome is None:
                    left.append(c)
                    continue
                store_outcome(outcome, plan.cases_dir)
                rows[c.case_id] = _unjson(outcome.row)
                reused_from[c.case_id] = src.parent.name
                st = outcome.row.get("status")
                if st in counts:
                    counts[st] += 1
                sync_csv()
                report(c.case_id, "reused")
            todo = left
            if reused_from:
                names = sorted(set(reused_from.values()))
                report(message=f"{len(reused_from)} case(s) taken from {', '.join(names)} (the same config hash: "
                                "the same inputs and model code; --no-reuse runs them again)")
        for outcome in ex.run(todo):
            store_outcome(outcome, plan.cases_dir)
            rows[outcome.case_id] = _unjson(outcome.row)
            st = outcome.row.get("status")
            if st in counts:
                counts[st] += 1
            sync_csv()
            report(outcome.case_id, st)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        # a case stored just as the interrupt arrived (its record written, its row not yet taken)
        # is finished: metrics.csv must hold exactly the folder's valid records
        for c in plan.cases:
            if c.case_id not in rows:
                row, _ = load_completed(plan.cases_dir, c.case_id, c.config_hash)
                if row is not None:
                    rows[c.case_id] = row  # as read at the start (load_completed)
        csv = sync_csv()
    mine_rows = [rows[c.case_id] for c in plan.cases if c.case_id in rows]
    return SweepSummary(
        rows=mine_rows,
        total=len(plan.cases),
        ran=len(rows) - skipped - len(reused_from),
        skipped=skipped,
        failed=counts["failed"],
        diverged=counts["diverged"],
        rerun_reasons=reasons,
        wall_time=time.perf_counter() - t0,
        metrics_csv=csv,
        interrupted=interrupted,
        reused_from=reused_from,
    )


def study_root_entropy(root_seed: int | None) -> int:
    """The root entropy of a study: its configured root seed, or fresh entropy."""
    if root_seed is not None:
        return int(root_seed)
    return int(np.random.SeedSequence().entropy)


def _duplicate(option: str, given: str, key: str) -> str:
    return (f"{option}: '{given}' is named '{key}', like another {option[2:]} of this run "
            "(expected each name once; a file's results are stored under its name, so one would "
            f"silently replace the other: give the file another 'name:')")


def plan_from_config(
    *,
    study: str | None = None,
    scenarios: list[str] | None = None,
    controllers: list[str] | None = None,
    duration: float | None = None,
    seeds: int | None = None,
    out: Path | None = None,
    root: Path,
    default_study: str = "table1",
) -> SweepPlan:
    """The sweep plan of ``wtftc simulate`` from names and overrides.

    The study (default ``table1``) gives the turbine, the scenarios, the
    controllers, the seeds, the root seed, the duration and the output folder;
    each option overrides its part. Scenario and controller names outside the
    study are loaded from the config search path. With overrides and no
    explicit study or ``out``, results go to ``results/simulate`` so that a
    short ad-hoc run never mixes with the study's own results.

    Raises
    ------
    ConfigError
        Unknown names (listing the valid ones) or invalid values.
    """
    from wtftc.config import load_controller, load_scenario, load_study
    from wtftc.errors import ConfigError

    st = load_study(study or default_study)
    problems: list[str] = []
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        problems.append(f"--duration: must be a finite number > 0 s (got {duration:g})")
    elif duration is not None and duration > MAX_DURATION_S:
        problems.append(f"--duration: too long (got {duration:g} s; expected at most {MAX_DURATION_S:g} s, "
                        "the same limit as a study's duration)")
    if seeds is not None and not 1 <= seeds <= 10000:
        problems.append(f"--seeds: out of range (got {seeds}; expected 1..10000, the same limit as a study's seeds)")
    scen: dict[str, Scenario] = {}
    for n in scenarios or list(st.scenarios):
        try:
            obj = st.scenarios[n] if n in st.scenarios else load_scenario(n)
        except ConfigError as exc:
            problems.extend(f"--scenario: {p}" for p in exc.problems)
            continue
        key = n if n in st.scenarios else obj.name  # a YAML path is keyed by its name
        if key in scen:
            problems.append(_duplicate("--scenario", n, key))
            continue
        scen[key] = obj
    ctrl: dict[str, Any] = {}
    for n in controllers or list(st.controllers):
        try:
            obj = st.controllers[n] if n in st.controllers else load_controller(n)
        except ConfigError as exc:
            problems.extend(f"--controller: {p}" for p in exc.problems)
            continue
        key = n if n in st.controllers else obj.name
        if key in ctrl:
            problems.append(_duplicate("--controller", n, key))
            continue
        ctrl[key] = obj
    if problems:
        raise ConfigError(problems)
    overridden = any(x is not None for x in (scenarios, controllers, duration, seeds))
    if out is not None:
        out_dir = Path(out)
    elif overridden and study is None:
        out_dir = Path("results") / "simulate"
    else:
        out_dir = Path(st.output_dir)
    name = st.name if (study is not None or not overridden) else "simulate"
    return plan_sweep(
        study=name,
        turbine=st.turbine,
        scenarios=scen,
        controllers=ctrl,
        seeds=seeds if seeds is not None else st.seeds,
        root_entropy=study_root_entropy(st.root_seed),
        duration=duration if duration is not None else st.duration,
        out_dir=out_dir,
        root=root,
        wind_levels=st.mean_wind_levels_m_s,
        decimation=st.decimation,
    )
