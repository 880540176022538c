"""The library side of ``wtftc synthesize``, ``wtftc verify`` and ``wtftc tune``: returns lines, never prints.

A service layer: it resolves controller names through :mod:`wtftc.config`,
synthesises through :func:`wtftc.cache.ensure_controller` and checks with
:func:`wtftc.lpv.verify.verify_file`; :mod:`wtftc.cli` only prints what it
returns.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from pathlib import Path

from tabulate import tabulate

from wtftc.cache import ensure_controller
from wtftc.config import (
    LPVControllerConfig,
    ReferenceControllerConfig,
    available,
    default_turbine,
    load_controller,
    load_turbine,
    synthesis_config,
)
from wtftc.control.pi_tuning import TuningResult, pi_gains, tuning_cache_dir
from wtftc.errors import ConfigError
from wtftc.lpv.store import CacheWarning
from wtftc.lpv.verify import format_report, verify_file
from wtftc.turbine.aero import load_surface

__all__ = ["synthesis_names", "synthesize_targets", "verify_lines", "tuning_report", "pftc_plant_for",
           "bracket_table", "bracket_markdown"]


def _report_lines(report: dict) -> list[str]:
    head = (f"verify {report['name']}: gamma = {report['gamma']:.4f} (gamma_opt {report['gamma_opt']:.4f}, "
            f"solver status {report['status']}), grid {' x '.join(map(str, report['grid']))}, "
            f"{report['time_s']:.1f} s")
    table = tabulate(format_report(report), headers=["check", "result", "value", "limit", "what"], tablefmt="simple",
                     disable_numparse=True)  # keep the digits format_report chose (|z| next to 1)
    notes = [f"  {n}" for n in report.get("notes", [])]
    failed = [c["check"] for c in report["checks"] if not c["passed"]]
    cert = "PASSED" if report["passed"] else "FAILED"
    impl = "PASSED" if report.get("implementable", True) else "FAILED"
    tail = (f"verify: {'PASSED' if not failed else 'FAILED (' + ', '.join(failed) + ')'}: "
            f"certificate {cert}, implementability {impl}")
    return [head, table, *notes, tail]


def verify_lines(path: Path, n_grid: int = 15, *, progress=None, sample_time: float | None = None,
                 discretization: str | None = None, tightness: bool = True) -> tuple[bool, list[str]]:
    """Verify a file; (every check passed, lines to print). ``progress`` as in :func:`verify_file`."""
    report = verify_file(path, n_grid=n_grid, progress=progress, sample_time=sample_time,
                         discretization=discretization, tightness=tightness)
    return report["all_passed"], _report_lines(report)


def synthesis_names(spec: str) -> list[str]:
    """Names of the controllers to synthesise from ``--controller``.

    ``all``: every LPV controller config on the search path that owns its
    synthesis (``synthesis_of`` aliases share their target's). Otherwise a
    comma-separated list of names or paths; an alias stands for its target.
    Unknown or non-LPV names raise :class:`wtftc.errors.ConfigError` (listing
    the valid names).
    """
    if spec.strip() == "all":
        out = []
        for name in available("controller"):
            cfg = load_controller(name)
            if isinstance(cfg, LPVControllerConfig) and cfg.synthesis_of is None:
                out.append(name)
        return out
    names = [n.strip() for n in spec.split(",") if n.strip()]
    if not names:
        raise ConfigError(["--controller: give controller names or 'all'"])
    out, problems = [], []
    for name in names:
        cfg = load_controller(name)
        if not isinstance(cfg, LPVControllerConfig):
            lpv = [n for n in available("controller")
                   if isinstance(load_controller(n), LPVControllerConfig)]
            problems.append(f"--controller: '{name}' is a {cfg.type} controller, not an LPV controller "
                            f"(expected one of: {', '.join(lpv)}, all)")
            continue
        base = synthesis_config(cfg).name if cfg.synthesis_of else name
        if base not in out:
            out.append(base)
    if problems:
        raise ConfigError(problems)
    return out


def synthesis_time_hint(cfg) -> str:
    """What a fresh synthesis of the LPV config ``cfg`` costs, in words, from its number of SDP solves.

    Measured on the 2-core CI machine (docs/pftc.md, Synthesis time): with the pole disk in the final
    solve only, a PFTC solve takes 4-15 s (the paper-ratio PFTC's nine 53.5-88 s in all), the
    verification about 25 s."""
    passive = getattr(cfg, "passive", None)
    if getattr(cfg, "fault_tolerance", "active") != "passive" or passive is None:
        return "about a minute (2 SDP solves, then the verification)"
    if passive.method == "two_step":
        return "one to two minutes (about 5 SDP solves, then the verification)"
    n = 7 + passive.refine_iterations
    return f"one to three minutes (up to {n} SDP solves of 4-15 s each, then the verification)"


def synthesize_targets(names: list[str], *, root: Path, force: bool = False, progress=None,
                       turbine=None) -> Iterator[str]:
    """Synthesise (or reuse) each named controller for ``turbine`` (None: :func:`default_turbine`) under
    the results root ``root``; yields progress lines.

    ``progress(name, line)`` gets a line per solved PFTC step while a synthesis runs."""
    turbine = default_turbine() if turbine is None else turbine
    for name in names:
        cfg = load_controller(name)
        if getattr(cfg, "type", None) != "lpv":
            yield f"{name}: not an LPV controller (type {cfg.type}); skipped"
            continue
        yield f"{name}: checking the cache; a fresh synthesis with verification takes {synthesis_time_hint(cfg)}"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            step_line = None if progress is None else (
                lambda st, n=name: progress(n, f"{st.kind}: {st.status}"
                                            + (f", gamma_n = {st.gamma:.4g}" if st.gamma == st.gamma else "")
                                            + (f" ({st.info.wall_time:.0f} s)" if st.info else "")))
            res = ensure_controller(cfg, turbine, root=root, force=force,
                                    verify_fn=lambda p: verify_file(p), progress=step_line)
        for w in caught:
            if issubclass(w.category, CacheWarning):
                yield f"{name}: warning: {w.message}"
        if res.built:
            yield f"{name}: synthesised and verified -> {res.path} (entry {res.entry.name})"
            yield from _report_lines(res.verification)
        else:
            yield f"{name}: up to date -> {res.path} (entry {res.entry.name})"


def tuning_report(names: list[str] | None = None, turbine_name: str = "sloth2010", *,
                  root: Path | None = None) -> list[tuple[str, TuningResult]]:
    """The gains and margins of reference-type controllers by name (default: every one on the search path).

    ``root``: the results root whose stored tunings are used and filled
    (:func:`wtftc.control.pi_tuning.tuning_cache_dir`); None: tune in this process only.

    Raises ConfigError for an unknown name or a controller that is not a PI (type 'reference').
    """
    turbine = load_turbine(turbine_name)
    surface = load_surface(turbine.aerodynamics)
    cfgs = []
    if not names:
        for n in available("controller"):
            c = load_controller(n)
            if isinstance(c, ReferenceControllerConfig):
                cfgs.append((n, c))
    else:
        bad = []
        for n in names:
            c = load_controller(n)
            if not isinstance(c, ReferenceControllerConfig):
                bad.append(f"--controller: '{n}' is not a PI controller (got type '{c.type}'; expected type 'reference')")
            cfgs.append((n, c))
        if bad:
            raise ConfigError(bad)
    cache = None if root is None else tuning_cache_dir(root)
    return [(n, pi_gains(c, turbine, surface, cache_dir=cache)) for n, c in cfgs]


def passive_config(name: str):
    """The config of a passive LPV controller (ConfigError naming the key otherwise)."""
    cfg = load_controller(name)
    if getattr(cfg, "type", None) != "lpv" or cfg.fault_tolerance != "passive":
        raise ConfigError([f"controller '{name}' is not a passive LPV controller (type {cfg.type}, "
                           f"fault_tolerance {getattr(cfg, 'fault_tolerance', None)}); expected e.g. pftc"])
    return cfg


def pftc_plant_for(name: str):
    """(config, passive plant, delta_nominal) of a passive LPV controller config, for the PFTC tools."""
    from wtftc.lpv.design import model_from_config
    from wtftc.lpv.pftc import passive_plant

    cfg = passive_config(name)
    turbine = default_turbine()
    model = model_from_config(cfg, turbine, load_surface(turbine.aerodynamics))
    return cfg, passive_plant(model.plant, 1), 1.0  # normalised end of the larger omega_n^2 = fault-free


def bracket_table(bracket) -> object:
    """The bracket's points as a pandas DataFrame (one row per gamma_f)."""
    import pandas as pd

    return pd.DataFrame([p.row() for p in bracket.points])


def bracket_markdown(name: str, bracket, method: str) -> str:
    """A markdown report of :func:`wtftc.lpv.pftc.bracket_gamma_f`."""
    rows = [[f"{p.gamma_f:.4f}", p.verdict, f"{p.gamma_n:.4f}", p.status,
             f"{p.gamma_lower:.4f}", f"{p.wall_time:.0f}", p.row()["steps"]] for p in bracket.points]
    table = tabulate(rows, headers=["gamma_f", "verdict", "gamma_n", "final status", "relaxation bound on gamma_n",
                                    "time [s]", "steps (status, gamma)"], tablefmt="github")
    return "\n".join([
        f"# gamma_f bracket of {name} (method {method})",
        "",
        f"- robust relaxation: {bracket.robust_lower_status}, gamma = {bracket.robust_lower:.4f}: "
        "every gamma_f below it is proven infeasible for the spec gamma_n <= gamma_f",
        f"- largest proven infeasible gamma_f: {bracket.largest_infeasible:.4f}",
        f"- smallest certified gamma_f: {bracket.smallest_certified:.4f}",
        f"- wall time: {bracket.wall_time:.0f} s",
        "",
        table,
        "",
    ])
