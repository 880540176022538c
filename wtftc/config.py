"""Configuration schema and loaders: turbines, scenarios, controllers, studies.

One place for each setting. The plant, wind and scenario models live in
:mod:`wtftc.params` and the LPV design blocks (weights, scheduling, lyapunov,
solver, scaling, passive) in :mod:`wtftc.lpv.settings`, which the model and
the synthesis consume directly (reused here, never duplicated); this module
adds the controller and study models, the YAML loaders and the checks that
need more than one field (unit slips, wind ranges, cross references).

Names resolve against ``configs/{turbine,scenarios,controllers,studies}/NAME.yaml``
on the search path: every folder in ``$WTFTC_CONFIG_DIR`` (``os.pathsep``
separated), then ``./configs``, then the shipped ones (package ``wtftc.configs``,
the repository's top-level ``configs/`` in a checkout). A turbine
or scenario file may start from a named preset (``preset: sloth2010``) and
override only some fields; a study may give its turbine as a name or as
such a mapping.

Every problem is collected and raised together as one
:class:`wtftc.errors.ConfigError`, one line each:
``file:line: dotted.key: what is wrong (got X; expected ...)``.

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, "Active and passive fault-tolerant
   LPV control of wind turbines", ACC 2010.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import os
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, Field, ValidationError, model_validator

from wtftc.control.fault_estimator_settings import FaultEstimatorSettings
from wtftc.errors import ConfigError
from wtftc.lpv.settings import (
    LPVLyapunov,
    LPVModelSettings,
    LPVPassive,
    LPVScaling,
    LPVScheduling,
    LPVSolver,
    LPVWeights,
    Pair,
)
from wtftc.params import Frozen, PitchSystem, Scenario, Turbine
from wtftc.yamlio import LineDict, load_yaml, origin_of

__all__ = [
    "KINDS",
    "WIND_VALID_RANGE_M_S",
    "ReferenceControllerConfig",
    "LPVWeights",
    "LPVScheduling",
    "LPVLyapunov",
    "LPVSolver",
    "LPVScaling",
    "LPVModelSettings",
    "LPVRuntime",
    "LPVPassive",
    "LPVControllerConfig",
    "RoscoControllerConfig",
    "ControllerConfig",
    "CaseRef",
    "StudySpec",
    "Study",
    "ValidationResult",
    "search_path",
    "shipped_configs",
    "available",
    "resolve",
    "load_turbine",
    "load_scenario",
    "load_controller",
    "load_study",
    "default_turbine",
    "synthesis_config",
    "load_any",
    "validate_files",
    "show_config",
    "digest",
    "schema_rows",
    "schema_markdown",
]

# Wind speeds the aerodynamic surface is trusted at [m/s]. Conservative: the
# benchmark Cp table spans lambda in [1, 13], i.e. 7.5..98 m/s at rated rotor
# speed; 3..40 m/s also bounds the turbulent excursions our runs see.
WIND_VALID_RANGE_M_S: tuple[float, float] = (3.0, 40.0)

# kind -> folder under configs/
KINDS: dict[str, str] = {
    "turbine": "turbine",
    "scenario": "scenarios",
    "controller": "controllers",
    "study": "studies",
}
_REPO_CONFIGS = Path(__file__).resolve().parents[1] / "configs"  # a source checkout
_PKG_CONFIGS = Path(__file__).resolve().parent / "configs"  # an installed wheel


def shipped_configs() -> Path:
    """Folder of the configs shipped with the package.

    An installed wheel holds them inside the package as ``wtftc/configs``
    (``pyproject.toml`` maps the package ``wtftc.configs`` to the repository's
    top-level ``configs/``); a source checkout (or an editable install) uses
    that top-level ``configs/`` folder directly.
    """
    if _PKG_CONFIGS.is_dir():
        return _PKG_CONFIGS
    return _REPO_CONFIGS


# --------------------------------------------------------------------------- controllers


class PITuning(Frozen):
    """How the reference PI's gains are chosen (issue 14; :mod:`wtftc.control.pi_tuning`).

    ``rule: fixed``: ``kp`` and ``ki`` as given. ``rule: margins``: the tool
    computes them: Ki = ``ki_over_kp``*Kp and Kp the largest value for which
    the linearised loop at ``air_content_pct`` keeps GM >= ``gain_margin_db``
    and PM >= ``phase_margin_deg`` at every wind of ``wind_range_m_s`` (step
    ``wind_step_m_s``).
    """

    rule: Literal["fixed", "margins"] = Field("fixed", description="'fixed': kp, ki as given; 'margins': computed by the rule")
    gain_margin_db: float = Field(6.0, gt=0, le=40, description="minimum gain margin [dB] (margins rule)")
    phase_margin_deg: float = Field(45.0, gt=0, lt=90, description="minimum phase margin [deg] (margins rule)")
    ki_over_kp: float = Field(
        0.25, gt=0, le=10, description="fixed ratio Ki/Kp [1/s] (the PI zero); benchmark: 1/4 (K_p = 4, K_i = 1)"
    )
    air_content_pct: float = Field(
        7.0, ge=7.0, le=15.0, description="air content [%] the rule tunes for, within model (6)'s 7..15 %; 7 = fault-free"
    )
    wind_range_m_s: Pair = Field((18.0, 25.0), description="winds [m/s] the margins must hold at (full load, paper IV)")
    wind_step_m_s: float = Field(0.5, gt=0, le=10, description="step of the wind grid [m/s]")
    kp_search_deg_per_rad_s: Pair = Field(
        (0.05, 50.0), description="Kp search range [deg/(rad/s)]: log scan (61 points), then bisection"
    )

    @model_validator(mode="after")
    def _check(self) -> PITuning:
        lo, hi = self.wind_range_m_s
        if not lo <= hi:
            raise ValueError("wind_range_m_s must be increasing")
        klo, khi = self.kp_search_deg_per_rad_s
        if not 0 < klo < khi:
            raise ValueError("kp_search_deg_per_rad_s must be positive and increasing")
        return self


class ReferenceControllerConfig(Frozen):
    """The reference gain-scheduled PI pitch controller (paper Sec. IV)."""

    name: str = Field("reference", description="label in results")
    type: Literal["reference"] = "reference"
    kp: float = Field(4.0, gt=0, le=1000, description="proportional gain [deg/(rad/s)] on omega_g error (tuning.rule fixed)")
    ki: float = Field(1.0, ge=0, le=1000, description="integral gain [deg/(rad/s)/s] (tuning.rule fixed)")
    scheduled: bool = Field(False, description="scale the gains with the aerodynamic sensitivity dT_a/dbeta")
    schedule_reference_wind_m_s: float = Field(
        18.0, gt=0, lt=60, description="wind [m/s] at which the scheduled gains equal kp, ki; our choice (low end of full load)"
    )
    tuning: PITuning = Field(PITuning(), description="gain rule: fixed kp/ki, or computed from margins (issue 14)")

    @model_validator(mode="after")
    def _check_tuning(self) -> ReferenceControllerConfig:
        given = sorted({"kp", "ki"} & self.model_fields_set)
        if self.tuning.rule == "margins" and given:
            raise ValueError(
                f"{' and '.join(given)} given with tuning.rule 'margins', which computes the gains "
                f"(got {', '.join(f'{k} = {getattr(self, k):g}' for k in given)}; expected no kp/ki with rule "
                "'margins', or tuning.rule 'fixed')"
            )
        return self


class LPVRuntime(Frozen):
    """How the controller runs in the loop."""

    wind_source: Literal["estimator", "oracle"] = Field("estimator", description="theta_op from the wind estimator or the true wind")
    fault_source: Literal["estimator", "oracle"] = Field("estimator", description="theta_f from the fault estimator or the truth (AFTC only)")
    discretization: Literal["tustin", "zoh"] = Field("tustin", description="continuous controller -> 100 Hz; our choice")
    offset_time_constant_s: float = Field(
        30.0, ge=-1.0, le=1e4,
        description="low-pass [s] on the scheduling wind for the trajectory offsets beta_op(v); 0: unfiltered "
        "(unstable with the estimator: v_hat depends on beta), -1: frozen at the initial wind; LPV engineer",
    )
    fault_estimator: FaultEstimatorSettings = Field(
        FaultEstimatorSettings(), description="fault diagnosis settings (docs/diagnosis.md)"
    )


class LPVControllerConfig(Frozen):
    """An LPV controller: AFTC (fault measured) or PFTC (fault unmeasured)."""

    name: str = Field("aftc", description="label in results; also the cache file results/controllers/NAME.h5")
    type: Literal["lpv"] = "lpv"
    fault_tolerance: Literal["active", "passive"] = Field(description="AFTC: active; PFTC: passive (required)")
    weights: LPVWeights = LPVWeights()
    scheduling: LPVScheduling = LPVScheduling()
    model: LPVModelSettings = LPVModelSettings()
    lyapunov: LPVLyapunov = LPVLyapunov()
    solver: LPVSolver = LPVSolver()
    scaling: LPVScaling = LPVScaling()
    runtime: LPVRuntime = LPVRuntime()
    passive: LPVPassive = LPVPassive()
    synthesis_of: str | None = Field(
        None, exclude=True,
        description="reuse the synthesised controller of this LPV config (e.g. aftc) and change only `runtime` "
        "(e.g. the oracle theta_f); no second synthesis; left out of the cache key (docs/diagnosis.md)",
    )

    @model_validator(mode="after")
    def _check_synthesis_of(self) -> LPVControllerConfig:
        if self.synthesis_of is None:
            return self
        if self.synthesis_of == self.name:
            raise ValueError(f"synthesis_of must name another controller (got its own name '{self.name}')")
        extra = sorted(self.model_fields_set - {"name", "type", "fault_tolerance", "runtime", "synthesis_of"})
        if extra:
            raise ValueError(
                f"synthesis_of: {self.synthesis_of} takes the synthesis settings from '{self.synthesis_of}'; "
                f"remove {', '.join(extra)} (allowed with synthesis_of: name, type, fault_tolerance, runtime)"
            )
        return self


class RoscoControllerConfig(Frozen):
    """NREL's ROSCO: its compiled ``libdiscon.so`` called through the Bladed avrSWAP interface (issue 18).

    Needs the rosco wheel without its dependencies: ``pip install --no-deps
    rosco==2.10.6``. See :mod:`wtftc.control.rosco` and ``docs/nrel5mw.md``.
    """

    name: str = Field("rosco", description="label in results")
    type: Literal["rosco"] = "rosco"
    discon_in: str | None = Field(
        None, description="ROSCO parameter file (DISCON.IN) path; null: the rosco wheel's "
        "Examples/Test_Cases/NREL-5MW/DISCON.IN. Its PerfFileName is resolved against the file's folder, as ROSCO does",
    )
    library: str | None = Field(
        None, description="compiled controller (libdiscon.so) path; null: rosco/lib/libdiscon.so of the installed "
        "rosco wheel",
    )
    logging_level: int | None = Field(
        0, ge=0, le=3, description="overrides the DISCON.IN's LoggingLevel (0: no ROSCO .dbg files; any debug files go "
        "to the run's temporary folder and are deleted with it); null: the file's value",
    )


ControllerConfig = Annotated[
    ReferenceControllerConfig | LPVControllerConfig | RoscoControllerConfig, Field(discriminator="type")
]
_CONTROLLER_TYPES: dict[str, type[BaseModel]] = {
    "reference": ReferenceControllerConfig,
    "lpv": LPVControllerConfig,
    "rosco": RoscoControllerConfig,
}


# --------------------------------------------------------------------------- studies


class CaseRef(Frozen):
    """One (controller, scenario) case, e.g. the one that normalises a table."""

    controller: str = Field(description="controller name (in the study's controllers)")
    scenario: str = Field(description="scenario name (in the study's scenarios)")


class StudySpec(Frozen):
    """A study file as written: names, resolved by :func:`load_study`."""

    name: str = Field("table1", description="study name; results go to results/NAME")
    description: str = ""
    turbine: str | dict[str, Any] = Field("sloth2010", description="turbine preset name, or a mapping {preset: NAME, ...overrides}")
    controllers: Annotated[list[str], Field(min_length=1)] = Field(description="controller names")
    scenarios: Annotated[list[str], Field(min_length=1)] = Field(description="scenario names")
    seeds: int = Field(1, ge=1, le=10000, description="number of seeds per case [-]")
    root_seed: int = Field(2010, ge=0, description="root of numpy.random.SeedSequence [-], recorded with the results")
    duration: float | None = Field(None, gt=0, le=1e6, description="simulated time [s]; overrides every scenario's duration")
    normalize: CaseRef = Field(CaseRef(controller="aftc", scenario="nominal7"), description="case = 1.00 in the table; paper Table I")
    secondary_normalize: CaseRef | None = Field(
        CaseRef(controller="aftc", scenario="fault15"), description="case for the bracketed ratios; paper Table I"
    )
    mean_wind_levels_m_s: list[float] | None = Field(None, description="constant mean winds [m/s] to sweep instead of the scenarios' profiles")
    decimation: int = Field(10, ge=1, le=100000, description="store every N-th sample [-]")
    output_dir: str | None = Field(None, description="results folder; default results/NAME")


class Study(Frozen):
    """A resolved study: every name replaced by its validated config.

    ``scenarios`` already carry ``duration`` when the study overrides it.
    """

    name: str
    description: str = ""
    turbine: Turbine
    controllers: dict[str, ControllerConfig]
    scenarios: dict[str, Scenario]
    seeds: int
    root_seed: int
    duration: float | None
    normalize: CaseRef
    secondary_normalize: CaseRef | None
    mean_wind_levels_m_s: list[float] | None = None
    decimation: int = 10
    output_dir: str
    source: str | None = Field(None, description="file the study was read from")


# --------------------------------------------------------------------------- search path


def search_path() -> list[Path]:
    """Config folders, first match wins: $WTFTC_CONFIG_DIR, ./configs, the shipped configs."""
    dirs: list[Path] = []
    env = os.environ.get("WTFTC_CONFIG_DIR")
    if env:
        for p in env.split(os.pathsep):
            if not p:
                continue
            if not Path(p).is_dir():
                what = "not a folder" if Path(p).exists() else "folder not found"
                raise ConfigError([f"WTFTC_CONFIG_DIR: {p}: {what} (expected folders holding "
                                   "turbine/, scenarios/, controllers/ or studies/, separated by "
                                   f"'{os.pathsep}')"])
            dirs.append(Path(p))
    dirs.append(Path.cwd() / "configs")
    dirs.append(shipped_configs())
    out: list[Path] = []
    for d in dirs:
        r = d.resolve()
        if r not in out:
            out.append(r)
    return out


def available(kind: str) -> list[str]:
    """Names of the ``kind`` configs on the search path, sorted."""
    names: set[str] = set()
    for d in search_path():
        sub = d / KINDS[kind]
        if sub.is_dir():
            names.update(p.stem for p in sub.glob("*.yaml"))
    return sorted(names)


def _looks_like_path(s: str) -> bool:
    return s.endswith((".yaml", ".yml")) or "/" in s or os.sep in s


def _unknown_name(kind: str, name: str) -> str:
    valid = available(kind)
    close = difflib.get_close_matches(name, valid, n=1, cutoff=0.6)
    hint = f"did you mean '{close[0]}'? " if close else ""
    return f"unknown {kind} '{name}' ({hint}expected one of: {', '.join(valid) or '(none found)'})"


def resolve(kind: str, name_or_path: str | Path) -> Path:
    """Path of a config given by name (``fault15``) or by path.

    Raises
    ------
    ConfigError
        Unknown name (lists the valid ones) or missing file.
    """
    s = str(name_or_path)
    if isinstance(name_or_path, Path) or _looks_like_path(s) or Path(s).is_file():
        p = Path(s)
        if not p.exists():
            raise ConfigError([f"{s}: file not found"])
        return p
    for d in search_path():
        p = d / KINDS[kind] / f"{s}.yaml"
        _check_candidate(p)
        if p.is_file():
            return p
    raise ConfigError([f"{kind} '{s}': {_unknown_name(kind, s)}"])


def _check_candidate(p: Path) -> None:
    """A config file on the search path that exists but cannot be used is an error, never
    skipped (skipping it would silently run the next folder's config of the same name)."""
    if p.is_symlink() and not p.exists():
        raise ConfigError([f"{p}: broken symbolic link (it would shadow the config of the same "
                           "name further down the search path; fix or remove it)"])
    if p.exists() and not p.is_file():
        raise ConfigError([f"{p}: not a regular file (expected a YAML file)"])
    if p.is_file() and not os.access(p, os.R_OK):
        raise ConfigError([f"{p}: cannot read (permission denied)"])


# --------------------------------------------------------------------------- error formatting


def _dotted(loc: tuple[Any, ...]) -> str:
    out = ""
    for k in loc:
        if isinstance(k, int):
            out += f"[{k}]"
        else:
            out += ("." if out else "") + str(k)
    return out or "(top level)"


def _where(data: Any, loc: tuple[Any, ...], fallback: str) -> str:
    o = origin_of(data, loc)
    return f"{o[0]}:{o[1]}" if o else fallback


def _unwrap(ann: Any) -> list[Any]:
    """Candidate classes inside Optional / Annotated / list / dict / union annotations."""
    origin = typing.get_origin(ann)
    if origin is Annotated:
        return _unwrap(typing.get_args(ann)[0])
    if origin in (typing.Union, types.UnionType):
        return [c for a in typing.get_args(ann) for c in _unwrap(a)]
    if origin in (list, tuple):
        return [c for a in typing.get_args(ann) for c in _unwrap(a)]
    return [ann]


def _model_at(model: type[BaseModel], loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The model class that holds the key at ``loc`` (``loc`` excludes that key)."""
    cur: type[BaseModel] | None = model
    for key in loc:
        if isinstance(key, int) or cur is None:
            continue
        f = cur.model_fields.get(key)
        if f is None:
            return None
        subs = [c for c in _unwrap(f.annotation) if isinstance(c, type) and issubclass(c, BaseModel)]
        cur = subs[0] if subs else None
    return cur


def _field_info(model: type[BaseModel], loc: tuple[Any, ...]):
    parent = _model_at(model, tuple(k for k in loc[:-1]))
    if parent is None or not loc or not isinstance(loc[-1], str):
        return None
    return parent.model_fields.get(loc[-1])


def _got(value: Any) -> str:
    if isinstance(value, (dict, list)):
        s = json.dumps(value, default=str)
        return s if len(s) <= 60 else s[:57] + "..."
    if isinstance(value, str):
        return repr(value)
    return repr(value)


_BOUND_WORDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}
_TYPE_WORDS = {
    "float_type": "a number",
    "float_parsing": "a number",
    "int_type": "a whole number",
    "int_parsing": "a whole number",
    "int_from_float": "a whole number",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "string_type": "a string",
    "list_type": "a list",
    "tuple_type": "a list of two numbers",
    "dict_type": "a mapping",
    "model_type": "a mapping of keys",
    "model_attributes_type": "a mapping of keys",
}


def _slip_hint(key: str, value: Any) -> str:
    """Extra hint when a bound error looks like a unit mix-up."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return ""
    if key == "efficiency" and 1 < value <= 100:
        return f"; looks like percent: give a fraction, {value / 100:g}"
    if key.endswith("_hz") and value > 5:
        return f"; looks like rad/s: {value:g} rad/s = {value / (2 * math.pi):.3g} Hz"
    if key.endswith("_pct") and value > 100:
        return "; percent must lie in [0, 100]"
    return ""


def _format(err: dict[str, Any], model: type[BaseModel], data: Any, prefix: tuple[Any, ...], fallback: str) -> str:
    loc = tuple(err["loc"])
    full = prefix + loc
    where = _where(data, loc, fallback)
    key = _dotted(full)
    typ = err["type"]
    value = err.get("input")
    if typ == "extra_forbidden":
        parent = _model_at(model, loc[:-1])
        valid = sorted(parent.model_fields) if parent is not None else []
        name = str(loc[-1])
        removed = getattr(parent, "removed_keys", {}) if parent is not None else {}
        if name in removed:
            return f"{where}: {key}: unknown key ({removed[name]}; expected one of: {', '.join(valid)})"
        close = difflib.get_close_matches(name, valid, n=1, cutoff=0.5)
        if not close:
            close = [v for v in valid if v.lower() == name.lower()]
        hint = f"did you mean '{close[0]}'? " if close else ""
        return f"{where}: {key}: unknown key ({hint}expected one of: {', '.join(valid)})"
    if typ == "missing":
        return f"{where}: {key}: missing required key"
    fi = _field_info(model, loc)
    desc = f" [{fi.description}]" if fi is not None and fi.description else ""
    if typ in _BOUND_WORDS:
        bound = next(iter(err.get("ctx", {}).values()), "?")
        bound = f"{bound:g}" if isinstance(bound, float) else bound
        hint = _slip_hint(str(loc[-1]), value)
        return f"{where}: {key}: out of range (got {_got(value)}; expected {_BOUND_WORDS[typ]} {bound}{hint}){desc}"
    if typ == "literal_error":
        return f"{where}: {key}: invalid value (got {_got(value)}; expected {err['ctx']['expected']})"
    if typ in _TYPE_WORDS:
        tname = "mapping" if isinstance(value, dict) else "list" if isinstance(value, list) else type(value).__name__
        return f"{where}: {key}: wrong type (got {_got(value)}, a {tname}; expected {_TYPE_WORDS[typ]}){desc}"
    if typ in ("too_short", "too_long"):
        return f"{where}: {key}: {err['msg'].lower()} (got {_got(value)})"
    msg = err["msg"].removeprefix("Value error, ")
    if typ == "value_error" and isinstance(value, dict):
        return f"{where}: {key}: {msg}"
    return f"{where}: {key}: {msg} (got {_got(value)})"


def _nonfinite(data: Any, loc: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Key paths of inf / nan values."""
    out: list[tuple[Any, ...]] = []
    if isinstance(data, dict):
        for k, v in data.items():
            out += _nonfinite(v, loc + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _nonfinite(v, loc + (i,))
    elif isinstance(data, float) and not math.isfinite(data):
        out.append(loc)
    return out


def _validate(
    model: type[BaseModel], data: Any, *, prefix: tuple[Any, ...] = (), fallback: str = "<config>"
) -> tuple[Any, list[str]]:
    """Validate ``data`` against ``model``; return (instance or None, problem lines)."""
    problems: list[str] = []
    bad = _nonfinite(data)
    for loc in bad:
        problems.append(
            f"{_where(data, loc, fallback)}: {_dotted(prefix + loc)}: not a finite number "
            f"(got {_got(origin_value(data, loc))}; expected a finite number)"
        )
    try:
        return model.model_validate(data, strict=True), problems
    except ValidationError as exc:
        for err in exc.errors():
            loc = tuple(err["loc"])
            if any(loc[: len(b)] == b for b in bad):
                continue
            problems.append(_format(err, model, data, prefix, fallback))
        return None, problems


def origin_value(data: Any, loc: tuple[Any, ...]) -> Any:
    node = data
    for k in loc:
        node = node[k]
    return node


# --------------------------------------------------------------------------- merging and presets


def _merge(base: LineDict, over: LineDict) -> LineDict:
    """Deep merge ``over`` onto ``base``, keeping each key's own origin."""
    out = LineDict(source=over.source, line=over.line)
    for k, v in base.items():
        out[k] = v
        out.origins[k] = base.origins.get(k, (base.source, base.line))
    for k, v in over.items():
        if isinstance(v, LineDict) and isinstance(out.get(k), LineDict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
        out.origins[k] = over.origins.get(k, (over.source, over.line))
    return out


def _resolve_preset(kind: str, name: str, exclude: set[Path]) -> Path:
    """Like :func:`resolve`, but skip files already in the preset chain.

    So ``configs/scenarios/fault15.yaml`` in ``$WTFTC_CONFIG_DIR`` can say
    ``preset: fault15`` and extend the shipped one.
    """
    if _looks_like_path(name):
        return resolve(kind, name)
    for d in search_path():
        p = d / KINDS[kind] / f"{name}.yaml"
        if p.resolve() not in exclude:
            _check_candidate(p)
        if p.is_file() and p.resolve() not in exclude:
            return p
    if any((d / KINDS[kind] / f"{name}.yaml").is_file() for d in search_path()):
        raise ConfigError([f"{kind} '{name}': circular preset chain"])
    raise ConfigError([f"{kind} '{name}': {_unknown_name(kind, name)}"])


def _with_preset(kind: str, data: LineDict, chain: tuple[Path, ...] = ()) -> tuple[LineDict, list[str]]:
    """Apply ``preset: NAME`` (recursively); return the merged mapping and problems."""
    if not chain and data.source.endswith((".yaml", ".yml")):
        chain = (Path(data.source).resolve(),)
    if "preset" not in data:
        return data, []
    preset = data["preset"]
    where = _where(data, ("preset",), data.source)
    rest = LineDict(source=data.source, line=data.line)
    for k, v in data.items():
        if k != "preset":
            rest[k] = v
            rest.origins[k] = data.origins[k]
    if not isinstance(preset, str):
        return rest, [f"{where}: preset: wrong type (got {_got(preset)}; expected a {kind} name)"]
    try:
        path = _resolve_preset(kind, preset, set(chain))
        base = load_yaml(path)
    except ConfigError as exc:
        return rest, [f"{where}: preset: " + p.split(": ", 1)[1] if p.startswith(f"{kind} '") else p
                      for p in exc.problems]
    base, problems = _with_preset(kind, base, chain + (path.resolve(),))
    return _merge(base, rest), problems


#: Names become file and folder names (results/controllers/NAME.h5, results/NAME/,
#: case ids), so they are restricted to a charset that can never leave its folder.
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,79}$")
NAME_RULE = "letters, digits, '_', '-', '.', '+'; starting with a letter or digit; at most 80; no '..'"


def name_problem(name: Any) -> str | None:
    """Why ``name`` is not a safe config name, or None."""
    if not isinstance(name, str):
        return f"wrong type (got {_got(name)}; expected a name)"
    if not NAME_RE.match(name) or ".." in name:
        return f"unsafe name (got {name!r}; expected {NAME_RULE})"
    return None


def _name_checks(obj: Any, data: Any, fb: str, prefix: tuple[Any, ...] = ()) -> list[str]:
    name = getattr(obj, "name", None)
    why = name_problem(name)
    if why is None:
        return []
    return [f"{_where(data, ('name',), fb)}: {_dotted(prefix + ('name',))}: {why}"]


def _default_name(data: LineDict, source: str) -> None:
    if "name" not in data and source.endswith((".yaml", ".yml")):
        data["name"] = Path(source).stem
        data.origins["name"] = (source, data.line)


# --------------------------------------------------------------------------- semantic checks


def _check_wind(value: float, where: str, key: str) -> str | None:
    lo, hi = WIND_VALID_RANGE_M_S
    if not lo <= value <= hi:
        return (
            f"{where}: {key}: wind outside the aerodynamic surface's validity "
            f"(got {value:g} m/s; expected {lo:g}..{hi:g} m/s)"
        )
    return None


def _turbine_checks(t: Turbine, data: Any, prefix: tuple[Any, ...], fb: str) -> list[str]:
    out: list[str] = []

    def at(*loc: Any) -> tuple[str, str]:
        return _where(data, loc, fb), _dotted(prefix + loc)

    if t.aerodynamics.cp_model != "wtftc":  # a Cp file: read it now, so a bad one is this key's error
        from wtftc.turbine.aero import load_surface

        try:
            load_surface(t.aerodynamics)
        except Exception as exc:  # noqa: BLE001 - any failure to read the user's file is reported here
            w, k = at("aerodynamics", "cp_model")
            msg = str(exc) if str(exc) else type(exc).__name__
            out.append(f"{w}: {k}: cannot use this Cp surface file ({msg}; expected 'wtftc' or a "
                       "Cp_Ct_Cq text file path)")
    p = t.pitch
    if p.rate_limit_deg_s < 1.0:
        w, k = at("pitch", "rate_limit_deg_s")
        out.append(
            f"{w}: {k}: likely unit slip: this key is in deg/s, and {p.rate_limit_deg_s:g} deg/s is "
            f"implausibly slow; {p.rate_limit_deg_s:g} rad/s would be "
            f"{math.degrees(p.rate_limit_deg_s):.3g} deg/s (got {p.rate_limit_deg_s:g}; expected >= 1 deg/s, paper: 10)"
        )
    for key in ("natural_frequency_fault_free", "natural_frequency_high_air"):
        v = getattr(p, key)
        if v < 2.5:
            w, k = at("pitch", key)
            out.append(
                f"{w}: {k}: likely unit slip: this key is in rad/s; {v:g} looks like Hz "
                f"({v:g} Hz = {2 * math.pi * v:.3g} rad/s) (got {v:g}; expected >= 2.5 rad/s, paper: 11.11 / 5.73)"
            )
    if p.natural_frequency_high_air >= p.natural_frequency_fault_free:
        w, k = at("pitch", "natural_frequency_high_air")
        out.append(
            f"{w}: {k}: must be below natural_frequency_fault_free (air makes the actuator slower) "
            f"(got {p.natural_frequency_high_air:g} >= {p.natural_frequency_fault_free:g})"
        )
    if p.max_angle_deg < 2.0:
        w, k = at("pitch", "max_angle_deg")
        out.append(
            f"{w}: {k}: likely unit slip: this key is in degrees; {p.max_angle_deg:g} looks like rad "
            f"({math.degrees(p.max_angle_deg):.3g} deg) (got {p.max_angle_deg:g}; expected a few tens of degrees, benchmark: 90)"
        )
    g = t.generator
    if g.rated_speed > 500:
        w, k = at("generator", "rated_speed")
        out.append(
            f"{w}: {k}: likely unit slip: this key is in rad/s; {g.rated_speed:g} looks like rpm "
            f"({g.rated_speed:g} rpm = {g.rated_speed * math.pi / 30:.4g} rad/s) (got {g.rated_speed:g}; expected ~162 rad/s)"
        )
    elif g.rated_speed < 20:
        w, k = at("generator", "rated_speed")
        out.append(
            f"{w}: {k}: likely the rotor speed: this is the generator speed omega_g = N_g*omega_r [rad/s] "
            f"(got {g.rated_speed:g}; expected ~162 rad/s = 95 x 1.705)"
        )
    if t.converter.max_torque < g.rated_torque:
        w, k = at("converter", "max_torque")
        out.append(
            f"{w}: {k}: below the rated torque P_g,nom/(eta_g*omega_g,nom) = {g.rated_torque:.4g} N m "
            f"(got {t.converter.max_torque:g}; expected >= {g.rated_torque:.4g}; it is in N m, not kN m)"
        )
    return out


def _scenario_checks(
    s: Scenario, data: Any, prefix: tuple[Any, ...], fb: str, pitch: PitchSystem | None = None
) -> list[str]:
    """Semantic checks of a scenario; ``pitch`` sets the air-content range (default: the paper's 7..15 %)."""
    out: list[str] = []
    pitch = pitch if pitch is not None else PitchSystem()

    def at(*loc: Any) -> tuple[str, str]:
        return _where(data, loc, fb), _dotted(prefix + loc)

    m = s.wind.mean
    if m.kind == "constant":
        w, k = at("wind", "mean", "speed")
        if (msg := _check_wind(m.speed, w, k)) is not None:
            out.append(msg)
    elif m.kind == "piecewise_linear":
        for i, v in enumerate(m.speeds):
            w, k = at("wind", "mean", "speeds", i)
            if (msg := _check_wind(v, w, k)) is not None:
                out.append(msg)
    elif m.kind == "csv" and m.file and not Path(m.file).is_file():
        w, k = at("wind", "mean", "file")
        out.append(f"{w}: {k}: file not found (got '{m.file}')")
    timelines = [(("air_content",), s.air_content)]
    if s.air_content_per_blade is not None:
        timelines = [(("air_content_per_blade", i), a) for i, a in enumerate(s.air_content_per_blade)]
    lo, hi = pitch.air_content_fault_free_pct, pitch.air_content_high_air_pct
    for loc, a in timelines:
        for key in ("value_pct", "before_pct"):
            v = getattr(a, key)
            if v is not None and 0 < v < 1:
                w, k = at(*loc, key)
                out.append(
                    f"{w}: {k}: likely unit slip: this key is in percent; {v:g} looks like a fraction "
                    f"({v * 100:g} %) (got {v:g}; expected e.g. 7 or 15; use value_alpha for alpha in [0, 1])"
                )
            elif v is not None and not lo <= v <= hi:
                # (6) is defined between the fault-free and high-air points only; the kernel
                # used to clamp silently, so 40 % ran as 15 % while the row said 40 (issue 14)
                w, k = at(*loc, key)
                out.append(
                    f"{w}: {k}: outside the air-content model (6), defined for {lo:g}..{hi:g} % "
                    f"(alpha in [0, 1]) (got {v:g}; expected {lo:g}..{hi:g} %)"
                )
        for key in ("t_s", "t1_s", "t2_s"):
            v = getattr(a, key)
            if v is not None and v > s.duration:
                w, k = at(*loc, key)
                out.append(f"{w}: {k}: after the end of the run (got {v:g} s; expected <= duration = {s.duration:g} s)")
    de = s.diagnosis_error
    if de is not None and de.kind == "false_alarm" and not lo <= de.reported_air_content_pct <= hi:
        w, k = at("diagnosis_error", "reported_air_content_pct")
        out.append(
            f"{w}: {k}: outside the air-content model (6), defined for {lo:g}..{hi:g} % "
            f"(got {de.reported_air_content_pct:g}; expected {lo:g}..{hi:g} %)"
        )
    return out


def _controller_checks(c: Any, data: Any, prefix: tuple[Any, ...], fb: str) -> list[str]:
    out: list[str] = []

    def at(*loc: Any) -> tuple[str, str]:
        return _where(data, loc, fb), _dotted(prefix + loc)

    if isinstance(c, ReferenceControllerConfig):
        if c.kp < 0.2:
            w, k = at("kp")
            out.append(
                f"{w}: {k}: likely unit slip: this key is in deg/(rad/s); {c.kp:g} looks like rad/(rad/s) "
                f"(= {math.degrees(c.kp):.3g} deg/(rad/s)) (got {c.kp:g}; expected >= 0.2, default 4)"
            )
        w, k = at("schedule_reference_wind_m_s")
        if (msg := _check_wind(c.schedule_reference_wind_m_s, w, k)) is not None:
            out.append(msg)
        return out
    if isinstance(c, RoscoControllerConfig):  # the files are checked when the controller is built
        return out
    sch = c.scheduling
    for i, v in enumerate(sch.wind_range_m_s):
        w, k = at("scheduling", "wind_range_m_s", i)
        if (msg := _check_wind(v, w, k)) is not None:
            out.append(msg)
    if c.fault_tolerance == "passive" and sch.fault_rate != (0.0, 0.0):
        w, k = at("scheduling", "fault_rate")
        out.append(
            f"{w}: {k}: the PFTC's fault is an unmeasured, frozen parameter (paper (9b)) "
            f"(got [{sch.fault_rate[0]:g}, {sch.fault_rate[1]:g}]; expected [0, 0] with fault_tolerance: passive)"
        )
    hi = sch.fault_range[1]
    if hi < 15.0:
        w, k = at("scheduling", "fault_range")
        out.append(
            f"{w}: {k}: likely unit slip: theta_f = omega_n^2 [rad^2/s^2]; [{sch.fault_range[0]:g}, {hi:g}] "
            f"looks like omega_n [rad/s] (squared: [{sch.fault_range[0] ** 2:.4g}, {hi**2:.4g}]) "
            f"(expected ~[32.83, 123.4])"
        )
    o3 = c.weights.omega_3p
    if o3 is not None and o3 < 2.0:
        w, k = at("weights", "omega_3p")
        out.append(
            f"{w}: {k}: likely unit slip: this key is in rad/s; {o3:g} looks like Hz "
            f"({o3:g} Hz = {2 * math.pi * o3:.3g} rad/s) (got {o3:g}; expected ~5.1 rad/s = 3*omega_r,nom)"
        )
    elif o3 is not None and o3 > 20.0:
        w, k = at("weights", "omega_3p")
        out.append(
            f"{w}: {k}: likely unit slip: this key is in rad/s; {o3:g} looks like rpm "
            f"({o3:g} rpm = {o3 * math.pi / 30:.3g} rad/s) (got {o3:g}; expected ~5.1 rad/s = 3*omega_r,nom)"
        )
    return out


# --------------------------------------------------------------------------- builders


def _build_turbine(data: LineDict, *, prefix: tuple[Any, ...] = ()) -> tuple[Turbine | None, list[str]]:
    merged, problems = _with_preset("turbine", data)
    _default_name(merged, data.source)
    t, p2 = _validate(Turbine, merged, prefix=prefix, fallback=data.source)
    problems += p2
    if t is not None:
        problems += _name_checks(t, merged, data.source, prefix)
        problems += _turbine_checks(t, merged, prefix, data.source)
    return t, problems


def _build_scenario(data: LineDict) -> tuple[Scenario | None, list[str]]:
    merged, problems = _with_preset("scenario", data)
    _default_name(merged, data.source)
    s, p2 = _validate(Scenario, merged, fallback=data.source)
    problems += p2
    if s is not None:
        problems += _name_checks(s, merged, data.source)
        problems += _scenario_checks(s, merged, (), data.source)
    return s, problems


def _build_controller(data: LineDict) -> tuple[Any, list[str]]:
    _default_name(data, data.source)
    where = _where(data, ("type",), data.source)
    typ = data.get("type")
    valid = ", ".join(f"'{t}'" for t in _CONTROLLER_TYPES)
    if "type" not in data:
        return None, [f"{where}: type: missing required key (expected one of: {valid})"]
    if not isinstance(typ, str) or typ not in _CONTROLLER_TYPES:
        close = difflib.get_close_matches(str(typ), list(_CONTROLLER_TYPES), n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        return None, [f"{where}: type: unknown controller type (got {_got(typ)}; {hint}expected one of: {valid})"]
    model = _CONTROLLER_TYPES[typ]
    c, problems = _validate(model, data, fallback=data.source)
    if c is not None:
        problems += _name_checks(c, data, data.source)
        problems += _controller_checks(c, data, (), data.source)
    return c, problems


def _build_study(data: LineDict) -> tuple[Study | None, list[str]]:
    _default_name(data, data.source)
    src = data.source
    spec, problems = _validate(StudySpec, data, fallback=src)
    if spec is None:
        return None, problems
    problems += _name_checks(spec, data, src)

    # turbine: a name or {preset: NAME, overrides}
    turbine: Turbine | None = None
    if isinstance(spec.turbine, str):
        tdata = _load_ref("turbine", spec.turbine, data, ("turbine",), problems)
        if tdata is not None:
            turbine, p = _build_turbine(tdata)
            problems += p
    else:
        tdata = data["turbine"]
        if "preset" not in tdata:
            tdata = _merge(LineDict({"preset": "sloth2010"}, source=src, line=tdata.line), tdata)
            tdata.origins["preset"] = (src, tdata.line)
        turbine, p = _build_turbine(tdata, prefix=("turbine",))
        problems += p

    def resolve_list(kind: str, key: str, builder) -> dict[str, Any]:
        out: dict[str, Any] = {}
        names = getattr(spec, key)
        for i, name in enumerate(names):
            if name in out:
                problems.append(f"{_where(data, (key, i), src)}: {key}[{i}]: duplicate name (got '{name}'; expected each once)")
                continue
            rdata = _load_ref(kind, name, data, (key, i), problems)
            if rdata is None:
                continue
            obj, p = builder(rdata)
            problems.extend(p)
            if obj is not None:
                out[name] = obj
        return out

    controllers = resolve_list("controller", "controllers", _build_controller)
    scenarios = resolve_list("scenario", "scenarios", _build_scenario)
    if spec.duration is not None:
        scenarios = {k: v.model_copy(update={"duration": spec.duration}) for k, v in scenarios.items()}
        for name, s in scenarios.items():
            for a in s.blade_air_content():
                late = [t for t in (a.t_s, a.t1_s, a.t2_s) if t is not None and t > spec.duration]
                if late:
                    problems.append(
                        f"{_where(data, ('duration',), src)}: duration: ends before scenario '{name}' changes "
                        f"its air content (got {spec.duration:g} s; expected >= {max(late):g} s)"
                    )
                    break
    for key in ("normalize", "secondary_normalize"):
        ref = getattr(spec, key)
        if ref is None:
            continue
        if ref.controller not in spec.controllers:
            problems.append(
                f"{_where(data, (key, 'controller'), src)}: {key}.controller: not in this study's controllers "
                f"(got '{ref.controller}'; expected one of: {', '.join(spec.controllers)})"
            )
        if ref.scenario not in spec.scenarios:
            problems.append(
                f"{_where(data, (key, 'scenario'), src)}: {key}.scenario: not in this study's scenarios "
                f"(got '{ref.scenario}'; expected one of: {', '.join(spec.scenarios)})"
            )
    if turbine is not None:  # the air-content range of the study's own turbine (scenarios alone: 7..15 %)
        lo, hi = turbine.pitch.air_content_fault_free_pct, turbine.pitch.air_content_high_air_pct
        for name, s in scenarios.items():
            vals = [v for a in s.blade_air_content() for v in (a.value_pct, a.before_pct) if v is not None]
            bad = [v for v in vals if not lo <= v <= hi]
            if bad:
                i = spec.scenarios.index(name)
                problems.append(
                    f"{_where(data, ('scenarios', i), src)}: scenarios[{i}]: air content outside the turbine's "
                    f"model (6) range (got {bad[0]:g} %; expected {lo:g}..{hi:g} %)"
                )
    for i, v in enumerate(spec.mean_wind_levels_m_s or []):
        if (msg := _check_wind(v, _where(data, ("mean_wind_levels_m_s", i), src), f"mean_wind_levels_m_s[{i}]")) is not None:
            problems.append(msg)
    if problems or turbine is None:
        return None, problems
    study = Study(
        name=spec.name,
        description=spec.description,
        turbine=turbine,
        controllers=controllers,
        scenarios=scenarios,
        seeds=spec.seeds,
        root_seed=spec.root_seed,
        duration=spec.duration,
        normalize=spec.normalize,
        secondary_normalize=spec.secondary_normalize,
        mean_wind_levels_m_s=spec.mean_wind_levels_m_s,
        decimation=spec.decimation,
        output_dir=spec.output_dir or f"results/{spec.name}",
        source=src,
    )
    return study, problems


def _load_ref(kind: str, name: str, data: LineDict, loc: tuple[Any, ...], problems: list[str]) -> LineDict | None:
    """Load a referenced config; on failure append problems located at ``loc``."""
    where = _where(data, loc, data.source)
    try:
        return load_yaml(resolve(kind, name))
    except ConfigError as exc:
        for p in exc.problems:
            if p.startswith(f"{kind} '"):
                p = f"{where}: {_dotted(loc)}: " + p.split(": ", 1)[1]
            problems.append(p)
        return None


_BUILDERS = {
    "turbine": _build_turbine,
    "scenario": _build_scenario,
    "controller": _build_controller,
    "study": _build_study,
}


def _load(kind: str, name_or_path: str | Path) -> Any:
    data = load_yaml(resolve(kind, name_or_path))
    obj, problems = _BUILDERS[kind](data)
    if problems:
        raise ConfigError(problems)
    return obj


def load_turbine(name_or_path: str | Path) -> Turbine:
    """Load a turbine by preset name (``sloth2010``) or YAML path.

    Raises
    ------
    ConfigError
        With every problem found, one line each.
    """
    return _load("turbine", name_or_path)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a scenario by name (``fault15``) or YAML path. Raises ConfigError."""
    return _load("scenario", name_or_path)


def load_controller(name_or_path: str | Path) -> ReferenceControllerConfig | LPVControllerConfig:
    """Load a controller config by name (``aftc``) or YAML path. Raises ConfigError."""
    return _load("controller", name_or_path)


def load_study(name_or_path: str | Path) -> Study:
    """Load and resolve a study by name (``table1``) or YAML path. Raises ConfigError."""
    return _load("study", name_or_path)


def default_turbine() -> Turbine:
    """The turbine of the default study (table1).

    A broken ``table1`` (say, one in ``$WTFTC_CONFIG_DIR``) is a ConfigError naming the
    file, never a silent fall-back to another turbine."""
    return load_study("table1").turbine


def synthesis_config(cfg: LPVControllerConfig) -> LPVControllerConfig:
    """The config whose synthesis ``cfg`` runs: ``cfg`` itself, or the controller named by
    ``cfg.synthesis_of`` (same cache entry, so no second synthesis). Raises ConfigError."""
    name = getattr(cfg, "synthesis_of", None)
    if name is None:
        return cfg
    base = load_controller(name)
    problems = []
    if not isinstance(base, LPVControllerConfig):
        problems.append(f"controller '{cfg.name}': synthesis_of: '{name}' is not an LPV controller (type '{base.type}')")
    elif base.synthesis_of is not None:
        problems.append(
            f"controller '{cfg.name}': synthesis_of: '{name}' itself has synthesis_of: '{base.synthesis_of}'; "
            "name the synthesised controller directly"
        )
    elif base.fault_tolerance != cfg.fault_tolerance:
        problems.append(
            f"controller '{cfg.name}': fault_tolerance '{cfg.fault_tolerance}' differs from '{name}' "
            f"('{base.fault_tolerance}')"
        )
    if problems:
        raise ConfigError(problems)
    return base


# --------------------------------------------------------------------------- validate / show


@dataclass
class ValidationResult:
    """Outcome of validating one file."""

    path: str
    kind: str | None
    name: str | None
    problems: list[str] = field(default_factory=list)
    config: Any = None


_TURBINE_KEYS = {"aerodynamics", "drive_train", "pitch", "converter", "generator", "tower", "measurement"}
_SCENARIO_KEYS = {"air_content", "air_content_per_blade", "wind", "duration", "seed"}
_DIR_KIND = {**{v: k for k, v in KINDS.items()}, **{k: k for k in KINDS}}


def infer_kind(path: str | Path, data: dict) -> str | None:
    """Kind of a config from its folder name, else from its keys."""
    parent = Path(path).parent.name
    if parent in _DIR_KIND:
        return _DIR_KIND[parent]
    keys = set(data)
    if {"controllers", "scenarios"} & keys:
        return "study"
    if "type" in keys or "fault_tolerance" in keys:
        return "controller"
    if _TURBINE_KEYS & keys:
        return "turbine"
    if _SCENARIO_KEYS & keys:
        return "scenario"
    if "preset" in keys:
        return None
    return None


def load_any(name_or_path: str | Path, kind: str | None = None) -> tuple[str, Any]:
    """Load a config of any kind; a bare name is looked up in every kind.

    Returns
    -------
    (kind, config)
    """
    s = str(name_or_path)
    if kind is None and not (isinstance(name_or_path, Path) or _looks_like_path(s) or Path(s).is_file()):
        hits = [k for k in KINDS if s in available(k)]
        if len(hits) > 1:
            raise ConfigError([f"'{s}': ambiguous name, found as {' and '.join(hits)} (use --kind)"])
        if not hits:
            every = sorted({n for k in KINDS for n in available(k)})
            close = difflib.get_close_matches(s, every, n=1, cutoff=0.6)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise ConfigError([f"'{s}': unknown config name ({hint}expected one of: {', '.join(every)})"])
        kind = hits[0]
    if kind is None:
        path = resolve("study", s)  # a path: the kind is irrelevant to resolve()
        data = load_yaml(path)
        kind = infer_kind(path, data)
        if kind is None:
            raise ConfigError(
                [f"{path}:1: cannot tell which kind of config this is (expected it under configs/turbine, "
                 "scenarios, controllers or studies, or use --kind)"]
            )
    return kind, _load(kind, s)


def validate_files(paths: list[str | Path], kind: str | None = None) -> list[ValidationResult]:
    """Validate files; never raises for a bad file, collects its problems instead.

    An entry that is not an existing file and does not look like a path
    (``fault15``) is a config name, resolved on the search path (in ``kind``'s
    folder, or in every kind's: an ambiguous or unknown name is a problem).
    """
    results = []
    for path in paths:
        src = str(path)
        if not Path(src).exists() and not _looks_like_path(src):
            kinds = [kind] if kind else [k for k in KINDS if src in available(k)]
            if len(kinds) == 1:
                try:
                    path = resolve(kinds[0], src)
                    src = str(path)
                except ConfigError as exc:
                    results.append(ValidationResult(src, None, None, exc.problems))
                    continue
            else:
                every = sorted({n for k in KINDS for n in available(k)})
                why = (f"ambiguous name, found as {' and '.join(kinds)} (use --kind)" if kinds else
                       f"no such file, and not a config name (expected a YAML path or one of: {', '.join(every)})")
                results.append(ValidationResult(src, None, None, [f"{src}: {why}"]))
                continue
        try:
            data = load_yaml(path)
        except ConfigError as exc:
            results.append(ValidationResult(src, None, None, exc.problems))
            continue
        k = kind or infer_kind(path, data)
        if k is None:
            results.append(
                ValidationResult(
                    src, None, None,
                    [f"{src}:1: cannot tell which kind of config this is (expected it under configs/turbine, "
                     "scenarios, controllers or studies, or use --kind)"],
                )
            )
            continue
        obj, problems = _BUILDERS[k](data)
        name = getattr(obj, "name", None) if obj is not None else None
        results.append(ValidationResult(src, k, name, problems, obj))
    return results


class _ShowDumper(yaml.SafeDumper):
    """Block mappings; short lists of scalars on one line."""


def _repr_list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    flow = all(not isinstance(v, (dict, list)) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_ShowDumper.add_representer(list, _repr_list)


def show_config(name_or_path: str | Path, kind: str | None = None) -> str:
    """The resolved config, every default filled in, as YAML text."""
    k, obj = load_any(name_or_path, kind)
    body = yaml.dump(obj.model_dump(mode="json"), Dumper=_ShowDumper, sort_keys=False, width=100)
    return f"# {k}: {obj.name}\n{body}"


def digest(model: BaseModel) -> str:
    """SHA-256 (hex) of a config's canonical JSON: identifies it in caches and results."""
    text = json.dumps(model.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def schema_rows(
    model: type[BaseModel], prefix: str = "", defaults: BaseModel | None = None
) -> list[tuple[str, str, str, str, str]]:
    """(dotted key, type, default, bounds, description) for every leaf setting of ``model``.

    ``defaults`` is the instance whose values are the defaults (a nested
    model's default instance, e.g. ``Scenario.air_content = {value_pct: 7}``).
    """
    rows = []
    for name, f in model.model_fields.items():
        key = f"{prefix}{name}"
        ann = f.annotation
        origin = typing.get_origin(ann)
        if defaults is not None:
            d: Any = getattr(defaults, name)
            required = False
        elif f.is_required():
            d, required = None, True
        else:
            d = f.default_factory() if f.default_factory is not None else f.default
            required = False
        if isinstance(ann, type) and issubclass(ann, BaseModel) and origin is None:
            rows += schema_rows(ann, key + ".", d if isinstance(d, BaseModel) else None)
            continue
        bounds = []
        for m in f.metadata:
            for attr, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="),
                              ("min_length", "len >="), ("max_length", "len <=")):
                v = getattr(m, attr, None)
                if v is not None:
                    bounds.append(f"{sym} {v:g}" if isinstance(v, float) else f"{sym} {v}")
        if required:
            default = "(required)"
        else:
            default = json.dumps(d.model_dump(mode="json") if isinstance(d, BaseModel) else d, default=str)
        typ = str(ann).replace("typing.", "").replace("<class '", "").replace("'>", "")
        typ = typ.replace("wtftc.params.", "").replace("wtftc.config.", "")
        rows.append((key, typ, default, ", ".join(bounds), f.description or ""))
    return rows


def schema_markdown(model: type[BaseModel]) -> str:
    """The rows of ``docs/config.md``'s table for ``model``, one line per leaf of :func:`schema_rows`.

    ``tests/test_config.py`` requires every line to appear verbatim in the
    docs; regenerate a table with
    ``python -c "from wtftc import config; print(config.schema_markdown(config.LPVControllerConfig))"``.
    """

    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    lines = []
    for key, typ, default, bounds, desc in schema_rows(model):
        typ = typ.replace(" | ", " or ")
        lines.append(f"| `{key}` | {cell(typ)} | `{cell(default)}` | {cell(bounds)} | {cell(desc)} |")
    return "\n".join(lines)
