"""Run one simulation case and store it: one HDF5 time series + one metrics row.

A *case* is one (scenario, controller, seed) triple of a study. The parent
process builds a :class:`Case` (configs resolved, controller built, seed
derived, config hash computed); :func:`execute_case` runs it anywhere (this
process, a pool worker, a Dask worker) and returns a :class:`CaseOutcome`:
the metrics row and the case's HDF5 file as bytes, so that only the parent
writes to the results folder (:func:`store_outcome`, atomic: temp file, then
rename, then the completion record).

Seeds. Each case's seed is drawn from ``numpy.random.SeedSequence(root,
spawn_key=key)``, where ``key`` is derived from the case identity: the seed
index and a hash of the scenario's *wind* model. Everything else (worker,
order, executor) is irrelevant, so ``-j1``, ``-jN`` and Dask give the same
numbers. Controllers and air contents that share the wind model share the
wind and noise realisation (common random numbers), so comparisons between
them are paired.

Files of a case ``cases/<case_id>.h5`` (datasets with a CF ``units``
attribute, attached to the time coordinate ``t`` (an HDF5 dimension scale,
``standard_name`` time) and, for per-blade series, to ``blade``; root
attributes: the metrics row, the resolved configs, the hashes, the sample times,
the git SHA and the library versions: :func:`_write_h5`) and
``cases/<case_id>.done.json`` (the completion record: the row, the config
hash and the SHA-256 of the HDF5 file).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wtftc.control.interface import ControllerSpec
from wtftc.metrics import METRIC_COLUMNS, METRIC_UNITS, run_metrics
from wtftc.params import Scenario, Turbine

__all__ = [
    "Case",
    "CaseOutcome",
    "ROW_COLUMNS",
    "ROW_UNITS",
    "SERIES_UNITS",
    "UNITS_SIDECAR",
    "write_units_sidecar",
    "execute_row_base",
    "air_content_pct",
    "case_id_for",
    "case_seed",
    "config_hash",
    "model_code_hash",
    "make_case",
    "execute_case",
    "store_outcome",
    "load_completed",
    "load_completed_series",
    "run_case",
]

#: Columns of ``metrics.csv`` in order (the identity first, then the metrics).
ROW_COLUMNS: tuple[str, ...] = (
    "case_id",
    "study",
    "scenario",
    "controller",
    "controller_type",
    "air_content_pct",
    "mean_wind_m_s",
    "seed_index",
    "seed",
    "status",
    "reason",
    *METRIC_COLUMNS,
    "duration",
    "wall_time",
    "kernel_time",
    "pitch_rate_source",
    "config_hash",
    "code_hash",
    "package_version",
    "root_entropy",
)

#: Units of the stored time series (dataset attribute ``units``, CF; files before 0.2 used ``unit``).
SERIES_UNITS: dict[str, str] = {
    "t": "s",
    "omega_g": "rad/s",
    "omega_r": "rad/s",
    "beta": "rad",
    "beta_meas": "rad",
    "beta_ref": "rad",
    "T_g": "N m",
    "P_g": "W",
    "v_eff": "m/s",
    "v_hat": "m/s",
    "tower_x": "m",
    "theta_f_true": "rad^2/s^2",
    "theta_f_hat": "rad^2/s^2",
}

#: What the series are (dataset attribute ``long_name``).
SERIES_LONG_NAMES: dict[str, str] = {
    "t": "time",
    "omega_g": "generator speed (true)",
    "omega_r": "rotor speed (true)",
    "beta": "pitch angle per blade (true)",
    "beta_meas": "measured pitch angle per blade",
    "beta_ref": "pitch reference per blade",
    "T_g": "generator torque",
    "P_g": "generator power",
    "v_eff": "rotor-effective wind speed (true)",
    "v_hat": "estimated rotor-effective wind speed (the LPV controller's wind estimator)",
    "tower_x": "tower-top fore-aft displacement",
    "theta_f_true": "true omega_n^2, mean over the blades",
    "theta_f_hat": "omega_n^2 the LPV controller scheduled on (diagnosis after its error and the clip)",
}

#: Units of the columns of ``metrics.csv`` ("" for identity and text columns); written as
#: the sidecar :data:`UNITS_SIDECAR` next to it.
ROW_UNITS: dict[str, str] = {
    **{k: "" for k in ROW_COLUMNS},
    "air_content_pct": "%",
    "mean_wind_m_s": "m/s",
    **METRIC_UNITS,
    "duration": "s",
    "wall_time": "s",
    "kernel_time": "s",
}

#: File name of the units of ``metrics.csv``: a JSON object ``{column: unit}`` in its folder.
UNITS_SIDECAR = "metrics.units.json"


def air_content_pct(scenario: Scenario, turbine: Turbine) -> float:
    """Final mean air content over the blades [%] (the Table I grouping key)."""
    p = turbine.pitch
    vals = []
    for ac in scenario.blade_air_content():
        if ac.value_pct is not None:
            vals.append(ac.value_pct)
        else:
            a = float(ac.value_alpha)
            vals.append(p.air_content_fault_free_pct + a * (p.air_content_high_air_pct - p.air_content_fault_free_pct))
    return float(np.mean(vals))


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_.+" else "-" for c in name)


def case_id_for(scenario: str, controller: str, seed_index: int, duration: float | None = None) -> str:
    """File-system safe identity of a case: ``<scenario>__<controller>__s<k>``.

    ``duration`` [s]: given when the run's duration differs from the scenario's
    own, so that (say) a 10 s and a 600 s run of one scenario are two cases
    (``<scenario>-10s__<controller>__s<k>``), never one overwriting the other.
    """
    tag = "" if duration is None else f"-{float(duration):.6g}s"
    return f"{_safe(scenario + tag)}__{_safe(controller)}__s{seed_index:03d}"


def _sha(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def case_seed(root_entropy: int, scenario: Scenario, seed_index: int) -> int:
    """The seed of one case [-], from ``SeedSequence(root, spawn_key=key)``.

    ``key = (seed_index, h0, h1)`` with ``h0, h1`` two 32-bit words of the
    SHA-256 of the scenario's wind model, so the result depends only on the
    case identity (never on the worker or the order), and scenarios with the
    same wind share it.
    """
    digest = hashlib.sha256(scenario.wind.model_dump_json().encode()).digest()
    h0 = int.from_bytes(digest[:4], "little")
    h1 = int.from_bytes(digest[4:8], "little")
    ss = np.random.SeedSequence(int(root_entropy), spawn_key=(int(seed_index), h0, h1))
    return int(ss.generate_state(1, dtype=np.uint64)[0])


#: Package files whose change can change a simulated case (hashed into the config hash).
MODEL_SOURCES: tuple[str, ...] = (
    "params.py", "wind.py", "metrics.py", "_jit.py", "turbine", "control", "data",
    "sim/kernel.py", "sim/result.py", "sim/runner.py",
)


def model_code_hash() -> str:
    """SHA-256 (16 hex digits) of the sources that determine a case's numbers.

    The plant, wind, controllers, kernel, metrics and data files
    (:data:`MODEL_SOURCES`); not the CLI, the configs loader, the sweep
    machinery or the report, so editing those does not invalidate results.
    """
    from wtftc._jit import hash_sources

    h = hashlib.sha256()
    hash_sources(h, MODEL_SOURCES)
    return h.hexdigest()[:16]


def _spec_digest(spec: ControllerSpec) -> str:
    h = hashlib.sha256()
    h.update(str(int(spec.kind)).encode())
    h.update(np.ascontiguousarray(spec.params, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(spec.state0, dtype=np.float64).tobytes())
    return h.hexdigest()


def config_hash(
    turbine: Turbine,
    scenario: Scenario,
    controller_cfg: Any,
    spec: ControllerSpec,
    *,
    seed: int,
    duration: float,
    decimation: int,
) -> str:
    """SHA-256 (16 hex digits) of everything that determines a case's result.

    The resolved turbine, scenario and controller configs, the built
    controller's numbers (so a re-synthesised controller invalidates its
    cases), the seed, the duration, the decimation and the model sources
    (:func:`model_code_hash`, so a changed kernel invalidates old results).
    """
    cfg_dump = controller_cfg.model_dump(mode="json") if hasattr(controller_cfg, "model_dump") else str(controller_cfg)
    return _sha(
        {
            "turbine": turbine.model_dump(mode="json"),
            "scenario": scenario.model_dump(mode="json"),
            "controller": cfg_dump,
            "spec": _spec_digest(spec),
            "seed": int(seed),
            "duration": float(duration),
            "decimation": int(decimation),
            "model_code": _model_code_hash_cached(),
        }
    )[:16]


@dataclass(frozen=True)
class Case:
    """Everything a worker needs to run one case (picklable)."""

    case_id: str
    study: str
    scenario_name: str
    controller_name: str
    controller_type: str
    seed_index: int
    seed: int
    duration: float
    decimation: int
    turbine: Turbine
    scenario: Scenario
    controller: ControllerSpec
    config_hash: str
    root_entropy: int
    controller_config: dict = field(default_factory=dict)


@dataclass(frozen=True)
class CaseOutcome:
    """A finished case: its metrics row and its HDF5 file as bytes."""

    case_id: str
    row: dict
    h5: bytes


def make_case(
    *,
    study: str,
    turbine: Turbine,
    scenario: Scenario,
    controller_cfg: Any,
    spec: ControllerSpec,
    seed_index: int,
    root_entropy: int,
    duration: float,
    decimation: int = 10,
    scenario_name: str | None = None,
) -> Case:
    """Assemble a :class:`Case` (seed derived from the identity, hash computed)."""
    sname = scenario_name or scenario.name
    seed = case_seed(root_entropy, scenario, seed_index)
    ch = config_hash(turbine, scenario, controller_cfg, spec, seed=seed, duration=duration, decimation=decimation)
    cdump = controller_cfg.model_dump(mode="json") if hasattr(controller_cfg, "model_dump") else {}
    return Case(
        case_id=case_id_for(sname, spec.name, seed_index,
                            None if float(duration) == float(scenario.duration) else duration),
        study=study,
        scenario_name=sname,
        controller_name=spec.name,
        controller_type=str(getattr(controller_cfg, "type", "")),
        seed_index=int(seed_index),
        seed=seed,
        duration=float(duration),
        decimation=int(decimation),
        turbine=turbine,
        scenario=scenario,
        controller=spec,
        config_hash=ch,
        root_entropy=int(root_entropy),
        controller_config=cdump,
    )


_MODEL_HASH: list[str] = []


def _model_code_hash_cached() -> str:
    if not _MODEL_HASH:
        _MODEL_HASH.append(model_code_hash())
    return _MODEL_HASH[0]


def _package_version() -> str:
    from wtftc import __version__

    return str(__version__)


def _code_hash() -> str:
    from wtftc._jit import source_hash

    return source_hash()


def _git_sha() -> str:
    """HEAD of the git checkout the package runs from, else ``"unknown"`` (an installed wheel)."""
    import subprocess

    pkg = Path(__file__).resolve().parents[1]
    if "site-packages" in pkg.parts or "dist-packages" in pkg.parts:
        return "unknown"
    try:
        top = subprocess.run(["git", "rev-parse", "--show-toplevel", "HEAD"], capture_output=True, text=True,
                             timeout=5, cwd=pkg)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    lines = top.stdout.split()
    if top.returncode != 0 or len(lines) != 2 or Path(lines[0]).resolve() != pkg.parent.resolve():
        return "unknown"
    return lines[1]


_GIT: list[str] = []


def git_sha() -> str:
    """Cached :func:`_git_sha` (one ``git`` call per process)."""
    if not _GIT:
        _GIT.append(_git_sha())
    return _GIT[0]


def library_versions() -> dict[str, str]:
    """Versions of Python and of the libraries that determine a case's numbers."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version(), "wtftc": _package_version()}
    for dist in ("numpy", "numba", "llvmlite", "scipy", "h5py", "pydantic"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = "n/a"
    return out


def _write_h5(buf: io.BytesIO, case: Case, result: Any, row: dict) -> None:
    import h5py

    ts = float(case.turbine.measurement.sample_time)
    with h5py.File(buf, "w") as f:
        t = f.create_dataset("t", data=np.asarray(result.t, float), compression="gzip", compression_opts=4,
                             shuffle=True)
        t.attrs.update(units="s", standard_name="time", long_name="time since the start of the run", axis="T")
        t.make_scale("t")
        n = t.shape[0]
        blade = f.create_dataset("blade", data=np.arange(1, 4, dtype=np.int8))
        blade.attrs.update(units="1", long_name="blade number")
        blade.make_scale("blade")
        for name, unit in SERIES_UNITS.items():
            if name == "t":
                continue
            val = getattr(result, name, None)
            if val is None:
                continue
            arr = np.asarray(val)
            if arr.dtype.kind != "f" or arr.ndim == 0 or arr.shape[0] != n:
                continue
            ds = f.create_dataset(name, data=arr, compression="gzip", compression_opts=4, shuffle=True)
            ds.attrs["units"] = unit
            ds.attrs["long_name"] = SERIES_LONG_NAMES.get(name, name)
            ds.dims[0].attach_scale(t)
            if arr.ndim == 2 and arr.shape[1] == 3:
                ds.dims[1].attach_scale(blade)
        for k, v in row.items():
            if v is None:
                continue
            f.attrs[k] = v
        f.attrs["metric_units"] = json.dumps(METRIC_UNITS)
        f.attrs["sample_time_s"] = ts  # control and measurement sample time of the run
        f.attrs["stored_sample_time_s"] = ts * case.decimation  # spacing of the stored series
        f.attrs["decimation"] = int(case.decimation)
        f.attrs["git_sha"] = git_sha()
        f.attrs["library_versions"] = json.dumps(library_versions())
        f.attrs["turbine_json"] = case.turbine.model_dump_json()
        f.attrs["scenario_json"] = case.scenario.model_dump_json()
        f.attrs["controller_json"] = json.dumps(case.controller_config)
        f.attrs["controller_info_json"] = json.dumps(case.controller.info, default=str)
        f.attrs["pitch_rate_source"] = "true pitch (actuator output), mean over the three blades"


def write_units_sidecar(folder: Path) -> Path:
    """Write ``<folder>/metrics.units.json`` (:data:`ROW_UNITS`) unless it is already current.

    ``pd.read_csv("metrics.csv")`` stays a plain read; the units come from
    ``json.load(open("metrics.units.json"))`` (or :func:`wtftc.load_results`,
    which puts them in ``df.attrs["units"]``).
    """
    path = Path(folder) / UNITS_SIDECAR
    data = (json.dumps(ROW_UNITS, indent=1) + "\n").encode()
    try:
        if path.read_bytes() == data:
            return path
    except OSError:
        pass
    _atomic_write(path, data)
    return path


def execute_row_base(case: Case) -> dict:
    """The identity and provenance columns of a case's ``metrics.csv`` row (no metrics yet)."""
    return {
        "case_id": case.case_id,
        "study": case.study,
        "scenario": case.scenario_name,
        "controller": case.controller_name,
        "controller_type": case.controller_type,
        "air_content_pct": air_content_pct(case.scenario, case.turbine),
        "mean_wind_m_s": _mean_wind_label(case.scenario),
        "seed_index": case.seed_index,
        "seed": str(case.seed),
        "duration": case.duration,
        "pitch_rate_source": "true_pitch",
        "config_hash": case.config_hash,
        "code_hash": _code_hash(),
        "package_version": _package_version(),
        "root_entropy": str(case.root_entropy),
    }


def execute_case(case: Case) -> CaseOutcome:
    """Run one case (in any process) and return its row and HDF5 bytes.

    A run that the kernel reports as diverged is a result (``status`` =
    ``"diverged"``, metrics up to ``t_end``); an exception in the run gives
    ``status`` = ``"failed"`` with the message in ``reason`` and no series.
    """
    from wtftc.sim.kernel import simulate

    start = time.perf_counter()
    base = execute_row_base(case)
    try:
        result = simulate(
            case.turbine,
            case.scenario,
            case.controller,
            seed=case.seed,
            duration=case.duration,
            decimation=case.decimation,
        )
    except Exception as exc:  # noqa: BLE001 - a failed case is data, not a crash of the sweep
        row = dict(base)
        row.update({k: math.nan for k in METRIC_COLUMNS})
        row.update(
            status="failed",
            reason=f"{type(exc).__name__}: {exc}",
            wall_time=time.perf_counter() - start,
            kernel_time=math.nan,
        )
        return CaseOutcome(case.case_id, _ordered(row), b"")
    row = dict(base)
    row.update(run_metrics(result, case.turbine.generator.rated_speed))
    row.update(
        status=str(result.status),
        reason=str(getattr(result, "reason", "") or ""),
        wall_time=time.perf_counter() - start,
        kernel_time=float(getattr(result, "kernel_time", math.nan)),
    )
    row = _ordered(row)
    buf = io.BytesIO()
    _write_h5(buf, case, result, row)
    return CaseOutcome(case.case_id, row, buf.getvalue())


def _mean_wind_label(scenario: Scenario) -> float:
    m = scenario.wind.mean
    if m.kind == "constant":
        return float(m.speed)
    if m.kind == "piecewise_linear":  # time-weighted mean over the breakpoints
        return float(np.trapezoid(m.speeds, m.times) / (m.times[-1] - m.times[0]))
    return math.nan


def _ordered(row: dict) -> dict:
    return {k: row.get(k) for k in ROW_COLUMNS}


_UMASK = os.umask(0)
os.umask(_UMASK)


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def store_outcome(outcome: CaseOutcome, cases_dir: Path) -> Path:
    """Write a case atomically: the HDF5 (temp + rename), then its completion record.

    Returns the path of the completion record. A case is complete only when
    its record exists and the HDF5's SHA-256 matches the record
    (:func:`load_completed`).
    """
    cases_dir = Path(cases_dir)
    h5_path = cases_dir / f"{outcome.case_id}.h5"
    digest = ""
    if outcome.h5:
        _atomic_write(h5_path, outcome.h5)
        digest = hashlib.sha256(outcome.h5).hexdigest()
    record = {
        "case_id": outcome.case_id,
        "config_hash": outcome.row.get("config_hash"),
        "h5_sha256": digest,
        "row": _jsonable(outcome.row),
    }
    record["record_sha256"] = _record_digest(record)
    rec_path = cases_dir / f"{outcome.case_id}.done.json"
    _atomic_write(rec_path, json.dumps(record, indent=1, sort_keys=True).encode())
    write_units_sidecar(cases_dir.parent)  # the units of the metrics.csv of this folder
    return rec_path


def _jsonable(row: dict) -> dict:
    out = {}
    for k, v in row.items():
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            v = None if math.isnan(v) else ("inf" if v > 0 else "-inf")
        out[k] = v
    return out


def _unjson(row: dict) -> dict:
    out = {}
    for k, v in row.items():
        if v is None and k in METRIC_COLUMNS + ("kernel_time", "wall_time"):
            v = math.nan
        elif v == "inf":
            v = math.inf
        elif v == "-inf":
            v = -math.inf
        out[k] = v
    return out


def _record_digest(record: dict) -> str:
    """SHA-256 of a completion record's content (every field but ``record_sha256``)."""
    body = {k: v for k, v in record.items() if k != "record_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, allow_nan=True).encode()).hexdigest()


#: Row fields that a case's HDF5 must carry as root attributes with the same value.
_CHECKED_FIELDS = ("case_id", "status", "seed", "config_hash", *METRIC_COLUMNS)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (float, int, np.floating, np.integer)) and isinstance(b, (float, int, np.floating, np.integer)):
        fa, fb = float(a), float(b)
        return fa == fb or (math.isnan(fa) and math.isnan(fb))
    return str(a) == str(b)


def _row_matches_h5(row: dict, data: bytes) -> str | None:
    """None if the HDF5 ``data`` carries ``row``'s identity and metrics, else what differs."""
    import h5py

    try:
        with h5py.File(io.BytesIO(data), "r") as f:
            attrs = dict(f.attrs)
    except Exception as exc:  # noqa: BLE001 - damaged file
        return f"unreadable series ({type(exc).__name__})"
    for k in _CHECKED_FIELDS:
        want = row.get(k)
        if want is None or (isinstance(want, float) and math.isnan(want)):
            continue
        got = attrs.get(k)
        if got is None or not _same(got, want):
            return f"record and series disagree on {k}"
    return None


def load_completed(cases_dir: Path, case_id: str, expected_hash: str | None = None) -> tuple[dict | None, str]:
    """The stored row of a finished case, or ``(None, why)`` if it must be re-run.

    Checks, in order: the completion record exists and parses, carries its own
    checksum (``record_sha256``) and names this case (else *corrupt record*);
    its config hash equals ``expected_hash`` (else *stale*); the HDF5 exists
    and its SHA-256 equals the recorded one (else *corrupt series*); the
    HDF5's root attributes carry the record's identity and metrics (else
    *record mismatch*). Failed cases (no HDF5) are returned as they are; the
    sweep decides whether to retry them.
    """
    row, why, _ = load_completed_series(cases_dir, case_id, expected_hash)
    return row, why


def load_completed_series(
    cases_dir: Path, case_id: str, expected_hash: str | None = None
) -> tuple[dict | None, str, bytes]:
    """:func:`load_completed` and the HDF5 bytes it checked (``b""`` for a failed case or none)."""
    cases_dir = Path(cases_dir)
    rec_path = cases_dir / f"{case_id}.done.json"
    if not rec_path.exists():
        return None, "missing", b""
    try:
        rec = json.loads(rec_path.read_text())
        row = _unjson(rec["row"])
        ok = (isinstance(rec, dict) and rec.get("record_sha256") == _record_digest(rec)
              and rec.get("case_id") == case_id and row.get("case_id") == case_id
              and rec.get("config_hash") == row.get("config_hash"))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None, "corrupt record", b""
    if not ok:
        return None, "corrupt record", b""
    if expected_hash is not None and rec.get("config_hash") != expected_hash:
        return None, "stale", b""
    data = b""
    if rec.get("h5_sha256"):
        h5_path = cases_dir / f"{case_id}.h5"
        try:
            data = h5_path.read_bytes()
        except OSError:
            return None, "missing series", b""
        if hashlib.sha256(data).hexdigest() != rec["h5_sha256"]:
            return None, "corrupt series", b""
        if _row_matches_h5(row, data) is not None:
            return None, "record mismatch", b""
    elif row.get("status") != "failed":
        return None, "missing series", b""
    return row, "ok", data


def run_case(
    turbine: Turbine,
    scenario: Scenario,
    controller_cfg: Any,
    *,
    root: Path,
    seed_index: int = 0,
    root_entropy: int | None = None,
    duration: float | None = None,
    out_dir: Path | None = None,
    study: str = "adhoc",
    decimation: int = 10,
) -> dict:
    """Build, run and (optionally) store one case; return its metrics row.

    Parameters
    ----------
    turbine, scenario : wtftc.params.Turbine, wtftc.params.Scenario
    controller_cfg : ReferenceControllerConfig or LPVControllerConfig
    root : pathlib.Path
        The results root (LPV controllers in ``root/results/controllers/``).
    seed_index : int
        Which seed of the case (0, 1, ...).
    root_entropy : int, optional
        Root of the seed sequence (default: ``scenario.seed``).
    duration : float, optional
        Simulated time [s] (default: ``scenario.duration``).
    out_dir : pathlib.Path, optional
        If given, the case is written to ``out_dir/cases/``.
    """
    from wtftc.sim.factory import build_controller

    spec = build_controller(controller_cfg, turbine, scenario, root=root)
    case = make_case(
        study=study,
        turbine=turbine,
        scenario=scenario,
        controller_cfg=controller_cfg,
        spec=spec,
        seed_index=seed_index,
        root_entropy=scenario.seed if root_entropy is None else root_entropy,
        duration=scenario.duration if duration is None else float(duration),
        decimation=decimation,
    )
    outcome = execute_case(case)
    if out_dir is not None:
        store_outcome(outcome, Path(out_dir) / "cases")
    return outcome.row
