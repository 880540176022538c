"""The controller cache service: cache keys, stable paths, ``ensure_controller``.

Entries are content-addressed: ``<root>/results/controllers/cache/<key>.h5`` where
``key`` is a SHA-256 of the resolved controller config, the turbine and the
code version (:func:`wtftc.lpv.store.code_version`, a hash of the sources that
shape the result). The stable path is an atomic copy of the current entry, keyed
by controller and turbine: ``results/controllers/<name>.h5`` for the paper's
turbine (``sloth2010`` as shipped), ``results/controllers/<name>@<turbine>.h5``
for any other (:func:`turbine_tag`), so a run for another turbine never replaces
it. ``root`` (the results root, the folder that holds ``results/``) is always
passed in: nothing here writes relative to the current folder.

The file format (atomic writes, the ``content_sha256`` over datasets and
attributes) is :mod:`wtftc.lpv.store`; the domain object read back is
:class:`wtftc.lpv.controller.LoadedController`. Here: a truncated, corrupted or
mismatched entry makes a :class:`~wtftc.lpv.store.CacheWarning` say why, and the
entry is rebuilt; a damaged stable file is repaired from a valid entry. A
:class:`filelock.FileLock` per controller name makes concurrent ``synthesize``
runs wait for each other: the second one finds the entry the first one wrote
and does not solve again.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import h5py

from wtftc.config import load_turbine, name_problem
from wtftc.errors import ConfigError
from wtftc.lpv.store import (
    FORMAT_VERSION,
    CacheError,
    CacheWarning,
    atomic_copy,
    check_file,
    code_version,
    write_controller,
)
from wtftc.turbine.aero import load_surface

__all__ = [
    "DEFAULT_TURBINE",
    "EnsureResult",
    "cache_key",
    "ensure_controller",
    "stable_path",
    "turbine_tag",
]

#: The turbine whose controllers keep the plain stable name ``<name>.h5``.
DEFAULT_TURBINE = "sloth2010"


def _surface_digest(turbine) -> str:
    """What the Cp surface is: ``wtftc`` (its data is in :func:`code_version`) or the SHA-256 of the file.

    A ``cp_model`` path is hashed by content, so an edited file, or a relative
    path that resolves to another file from another folder, is another key.
    """
    from wtftc.turbine.aero import SurfaceError, resolve_cp_model

    model = turbine.aerodynamics.cp_model
    if model == "wtftc":
        return model
    try:
        path = Path(resolve_cp_model(model))  # package:<file> is its shipped file's content
    except SurfaceError:
        return f"unknown:{model}"
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return f"unreadable:{path.resolve()}"


def cache_key(cfg, turbine) -> str:
    """Content address of a controller: resolved config + turbine (and its Cp file) + code version."""
    payload = {
        "controller": cfg.model_dump(mode="json"),
        # the torque law (issue 14) is a run-time controller piece: the synthesis does not use it
        "turbine": turbine.model_dump(mode="json", exclude={"torque_control"}),
        "cp_surface": _surface_digest(turbine),
        "code": code_version(),
        "format": FORMAT_VERSION,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:24]



# --------------------------------------------------------------------------- ensure


def _sha_json(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def turbine_tag(turbine) -> str:
    """Short name of a turbine for file names: its preset name when it is that preset as
    shipped (``sloth2010``), else ``<name>-<sha8>`` of its resolved parameters."""
    name = str(getattr(turbine, "name", "turbine"))
    try:
        same = load_turbine(name) == turbine
    except Exception:  # noqa: BLE001 - not a preset name
        same = False
    return name if same else f"{name}-{_sha_json(turbine.model_dump(mode='json'))[:8]}"


def stable_path(name: str, root: Path, turbine=None) -> Path:
    """The stable file of controller ``name`` built for ``turbine`` under the results root ``root``.

    ``results/controllers/<name>.h5`` for the default turbine (or ``turbine``
    None), ``results/controllers/<name>@<turbine_tag>.h5`` for any other.

    Raises
    ------
    ConfigError
        ``name`` is not a safe file name (it could leave the folder).
    """
    why = name_problem(name)
    if why is not None:
        raise ConfigError([f"controller name: {why}"])
    tag = None if turbine is None else turbine_tag(turbine)
    file = f"{name}.h5" if tag in (None, DEFAULT_TURBINE) else f"{name}@{tag}.h5"
    return Path(root) / "results" / "controllers" / file


def built_for(cfg, turbine) -> dict:
    """What a controller file was built for (attrs): the turbine, the config, and the run-time sampling."""
    return {
        "turbine_name": str(getattr(turbine, "name", "")),
        "turbine_tag": turbine_tag(turbine),
        "turbine_sha256": _sha_json(turbine.model_dump(mode="json")),
        "controller_config_sha256": _sha_json(cfg.model_dump(mode="json")),
        # the run-time sampling the implementability checks use (wtftc.lpv.verify.runtime_sampling)
        "sample_time": float(turbine.measurement.sample_time),
        "discretization": str(cfg.runtime.discretization),
    }


def _why_stale(path: Path, cfg, turbine, key: str) -> str:
    """Why the file at ``path`` is not the controller for (cfg, turbine, code): one phrase."""
    try:
        with h5py.File(path, "r") as f:
            a = dict(f.attrs)
    except Exception:  # noqa: BLE001
        return "the stable file is unreadable"
    want = built_for(cfg, turbine)
    parts = []
    if a.get("turbine_sha256") is not None and a.get("turbine_sha256") != want["turbine_sha256"]:
        parts.append(f"it was built for turbine '{a.get('turbine_tag')}'")
    if a.get("controller_config_sha256") is not None and a.get("controller_config_sha256") != want["controller_config_sha256"]:
        parts.append("the controller config changed")
    if a.get("code_version") is not None and a.get("code_version") != code_version():
        parts.append(f"the code changed (version {a.get('code_version')} -> {code_version()})")
    if int(a.get("format_version", -1)) != FORMAT_VERSION:
        parts.append(f"file format {a.get('format_version')} -> {FORMAT_VERSION}")
    return "; ".join(parts) or f"its cache key {a.get('cache_key')} differs from {key}"


@dataclass
class EnsureResult:
    """What :func:`ensure_controller` did."""

    path: Path
    entry: Path
    key: str
    built: bool
    warnings: list[str]
    verification: dict | None


def ensure_controller(cfg, turbine, *, root: Path, force: bool = False, verify_fn=None,
                      progress=None) -> EnsureResult:
    """Return the cached controller for ``cfg``, synthesising (and verifying) it if needed.

    ``verify_fn(tmp_path) -> dict`` must return a report with ``all_passed``
    (certificate and implementability, :func:`wtftc.lpv.verify.verify_file`; a
    report with only ``passed`` is read as that); a failed verification raises
    :class:`wtftc.lpv.design.SynthesisFailed` and nothing is cached. ``progress``
    reaches :func:`wtftc.lpv.design.design_controller` (the PFTC's steps).
    """
    from filelock import FileLock

    out = stable_path(cfg.name, root, turbine)
    cdir = out.parent / "cache"
    cdir.mkdir(parents=True, exist_ok=True)
    key = cache_key(cfg, turbine)
    entry = cdir / f"{key}.h5"
    notes: list[str] = []

    def note(msg: str) -> None:
        warnings.warn(msg, CacheWarning, stacklevel=3)
        notes.append(msg)

    with FileLock(str(out.parent / f".{out.stem}.lock")):
        if entry.exists() and not force:
            try:
                check_file(entry, key)
            except CacheError as exc:
                note(f"cache entry unusable, re-synthesising: {exc}")
            else:
                if not out.exists():
                    atomic_copy(entry, out)
                else:
                    try:
                        check_file(out, key)
                    except CacheError as exc:
                        atomic_copy(entry, out)
                        check_file(out, key)
                        note(f"repaired {out} from the valid cache entry {entry.name} (it was: {exc})")
                return EnsureResult(out, entry, key, False, notes, None)
        if force:
            note(f"re-synthesising {cfg.name}: --force given")
        elif out.exists():
            try:
                check_file(out, key)
                note(f"{out} matches but its cache entry is missing; re-synthesising to rebuild it")
            except CacheError as exc:
                note(f"re-synthesising {cfg.name}: {out} is not this controller "
                     f"({_why_stale(out, cfg, turbine, key)}; {exc})")
        elif not entry.exists():
            note(f"synthesising {cfg.name} for turbine '{turbine_tag(turbine)}': no cache entry for this "
                 f"config, turbine and code version (key {key})")
        # the SDP modules (and cvxpy, ~2 s to import) only when a synthesis runs: a cache hit,
        # as on every simulate of stored controllers, does without them (issue 17)
        from wtftc.lpv import design as lpv_design
        from wtftc.lpv.design import SynthesisFailed

        design = lpv_design.design_controller(cfg, turbine, load_surface(turbine.aerodynamics), progress=progress)
        made_for = built_for(cfg, turbine)
        report = None
        if verify_fn is not None:
            fd, tmp = tempfile.mkstemp(prefix=".verify.", suffix=".h5", dir=cdir)
            os.close(fd)
            try:
                write_controller(Path(tmp), design, key=key, built_for=made_for)
                report = verify_fn(Path(tmp))
            finally:
                Path(tmp).unlink(missing_ok=True)
            if not report.get("all_passed", report.get("passed", False)):
                failed = [c for c in report.get("checks", []) if not c.get("passed")]
                hint = ""
                if any(c.get("kind") == "implementability" for c in failed):
                    hint = ("; the controller is certified but cannot run at the sample time: set "
                            "solver.pole_radius_rad_s and solver.conditioning_resolve (docs/lpv.md, Implementability)")
                raise SynthesisFailed(
                    f"controller '{cfg.name}': the independent verification failed "
                    f"({', '.join(c['check'] for c in failed) or 'see the report'}); solver status "
                    f"'{design.result.status}'{hint}; nothing was cached"
                )
        write_controller(entry, design, key=key, verification=report, built_for=made_for)
        atomic_copy(entry, out)
        return EnsureResult(out, entry, key, True, notes, report)
