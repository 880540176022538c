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
2. runs the rest on an executor (:mod:`wtftc.sim.executors`), storing each
   finished case atomically as it arrives (so an interrupted sweep loses at
   most the cases in flight);
3. writes ``metrics.csv`` (one row per case, in plan order, so the file does
   not depend on the executor or the completion order) and
   ``resolved_config.yaml`` (every config resolved, the root entropy, the
   versions).

Progress goes to an optional callback (:class:`SweepProgress`); the library
never prints.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wtftc.params import Scenario, Turbine
from wtftc.sim.runner import (
    ROW_COLUMNS,
    Case,
    _atomic_write,
    load_completed,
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
]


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
    status: str | None = None  # status of case_id ("ok", "diverged", "failed", "skipped")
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
    wind_levels : list of float, optional
        Constant mean winds [m/s]; each scenario is run at each (case names
        ``<scenario>@<v>``).
    """
    from wtftc.control.factory import build_controller

    if seeds < 1:
        raise ValueError("seeds must be >= 1")
    scen = _expand_wind_levels(dict(scenarios), wind_levels)
    cases: list[Case] = []
    for sname, sc in scen.items():
        for cname, cfg in controllers.items():
            spec = build_controller(cfg, turbine, sc)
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


def write_metrics_csv(rows: list[dict], path: Path) -> Path:
    """Write rows (columns :data:`~wtftc.sim.runner.ROW_COLUMNS`) atomically as CSV."""
    import pandas as pd

    df = pd.DataFrame(rows, columns=list(ROW_COLUMNS))
    _atomic_write(Path(path), df.to_csv(index=False, float_format="%.17g").encode())
    return Path(path)


def write_resolved_config(plan: SweepPlan) -> Path:
    """``resolved_config.yaml``: every config resolved, the root entropy, versions."""
    import yaml

    from wtftc import __version__
    from wtftc._jit import source_hash

    def dump(obj):
        return obj.model_dump(mode="json") if hasattr(obj, "model_dump") else obj

    doc = {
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
            {"case_id": c.case_id, "seed": str(c.seed), "config_hash": c.config_hash} for c in plan.cases
        ],
    }
    path = plan.out_dir / "resolved_config.yaml"
    _atomic_write(path, yaml.safe_dump(doc, sort_keys=False).encode())
    return path


def run_sweep(
    plan: SweepPlan,
    executor=None,
    *,
    progress: Callable[[SweepProgress], None] | None = None,
    retry_failed: bool = True,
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

    Raises
    ------
    KeyboardInterrupt
        Passed on after the finished cases are stored (``metrics.csv`` is then
        written for the finished cases only, with ``interrupted`` noted).
    """
    from wtftc.sim.executors import SerialExecutor

    ex = executor if executor is not None else SerialExecutor()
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
    skipped = len(rows)
    counts = {"failed": 0, "diverged": 0}
    for r in rows.values():
        if r.get("status") in counts:
            counts[r["status"]] += 1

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

    msg = f"{skipped} of {len(plan.cases)} cases already finished"
    if reasons:
        kinds: dict[str, int] = {}
        for w in reasons.values():
            kinds[w] = kinds.get(w, 0) + 1
        msg += "; re-running " + ", ".join(f"{n} {w}" for w, n in sorted(kinds.items()))
    report(message=msg)
    interrupted = False
    try:
        for outcome in ex.run(todo):
            store_outcome(outcome, plan.cases_dir)
            rows[outcome.case_id] = outcome.row
            st = outcome.row.get("status")
            if st in counts:
                counts[st] += 1
            report(outcome.case_id, st)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        ordered = [rows[c.case_id] for c in plan.cases if c.case_id in rows]
        csv = write_metrics_csv(ordered, plan.out_dir / "metrics.csv")
        if executor is None:
            ex.close()
    return SweepSummary(
        rows=ordered,
        total=len(plan.cases),
        ran=len(rows) - skipped,
        skipped=skipped,
        failed=counts["failed"],
        diverged=counts["diverged"],
        rerun_reasons=reasons,
        wall_time=time.perf_counter() - t0,
        metrics_csv=csv,
        interrupted=interrupted,
    )


def study_root_entropy(root_seed: int | None) -> int:
    """The root entropy of a study: its configured root seed, or fresh entropy."""
    if root_seed is not None:
        return int(root_seed)
    return int(np.random.SeedSequence().entropy)


def plan_from_config(
    *,
    study: str | None = None,
    scenarios: list[str] | None = None,
    controllers: list[str] | None = None,
    duration: float | None = None,
    seeds: int | None = None,
    out: Path | None = None,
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
    if duration is not None and not duration > 0:
        problems.append(f"--duration: must be > 0 s (got {duration:g})")
    if seeds is not None and seeds < 1:
        problems.append(f"--seeds: must be >= 1 (got {seeds})")
    scen: dict[str, Scenario] = {}
    for n in scenarios or list(st.scenarios):
        try:
            obj = st.scenarios[n] if n in st.scenarios else load_scenario(n)
        except ConfigError as exc:
            problems.extend(f"--scenario: {p}" for p in exc.problems)
            continue
        scen[n if n in st.scenarios else obj.name] = obj  # a YAML path is keyed by its name
    ctrl: dict[str, Any] = {}
    for n in controllers or list(st.controllers):
        try:
            obj = st.controllers[n] if n in st.controllers else load_controller(n)
        except ConfigError as exc:
            problems.extend(f"--controller: {p}" for p in exc.problems)
            continue
        ctrl[n if n in st.controllers else obj.name] = obj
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
        wind_levels=st.mean_wind_levels_m_s,
        decimation=st.decimation,
    )
