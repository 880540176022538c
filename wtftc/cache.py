"""HDF5 cache of synthesised LPV controllers, and the ``load_controller`` API.

Entries are content-addressed: ``results/controllers/cache/<key>.h5`` where
``key`` is a SHA-256 of the resolved controller config, the turbine and the
code version (a hash of the sources that shape the result). The stable path
is an atomic copy of the current entry, keyed by controller and turbine:
``results/controllers/<name>.h5`` for the paper's turbine (``sloth2010`` as
shipped), ``results/controllers/<name>@<turbine>.h5`` for any other
(:func:`turbine_tag`), so a run for another turbine never replaces it.
The layout is documented in ``docs/cache-format.md``.

- Writes are atomic: a temp file in the same folder, then ``os.replace``.
- Every file carries ``content_sha256`` over its datasets *and* every
  attribute (a changed ``trajectory.omega_g_nom`` changes the result, so it
  is covered); a truncated, corrupted or mismatched (other key, other
  format) entry is detected, a :class:`CacheWarning` says why and the entry
  is rebuilt; a damaged stable file is repaired from a valid entry.
- A :class:`filelock.FileLock` per controller name makes concurrent
  ``synthesize`` runs wait for each other: the second one finds the entry the
  first one wrote and does not solve again.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from wtftc.errors import UsageError

__all__ = [
    "FORMAT_VERSION",
    "CacheWarning",
    "CacheError",
    "Parameter",
    "LoadedController",
    "load_controller",
    "cache_key",
    "code_version",
    "write_controller",
    "check_file",
    "ensure_controller",
    "stable_path",
    "turbine_tag",
    "DEFAULT_TURBINE",
]

#: The turbine whose controllers keep the plain stable name ``<name>.h5``.
DEFAULT_TURBINE = "sloth2010"

FORMAT_VERSION = 2  # 2: content_sha256 covers the attributes too
#: The sources that shape a controller's matrices: the model, the settings, the SDPs and the
#: plant data. Not the independent check (lpv/verify.py), the CLI glue (lpv/cli_support.py)
#: or this module (its file layout is FORMAT_VERSION, part of the key): editing those must not
#: re-run a half-minute synthesis that would give the same numbers.
_SOURCES = ("lpv/model.py", "lpv/settings.py", "lpv/synthesis.py", "lpv/pftc.py", "lpv/design.py", "lpv/realize.py",
            "turbine", "params.py", "data")


class CacheWarning(UserWarning):
    """A cache file was unusable and will be rebuilt."""


class CacheError(UsageError):
    """A cache file cannot be read (truncated, corrupt, wrong format, foreign).

    A :class:`wtftc.errors.UsageError`: given to ``wtftc verify`` it is the user's
    file that is wrong (exit 2, the file named), not wtftc."""


# --------------------------------------------------------------------------- keys


def code_version() -> str:
    """SHA-256 (16 hex) of the package version and the sources that shape a controller."""
    import wtftc
    from wtftc._jit import hash_sources

    h = hashlib.sha256(wtftc.__version__.encode())
    hash_sources(h, _SOURCES, suffixes=(".py", ".npz", ".csv"))
    return h.hexdigest()[:16]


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


def _git_sha() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
            cwd=Path(__file__).parent,
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _versions() -> dict[str, str]:
    import cvxpy
    import scipy

    out = {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
           "cvxpy": cvxpy.__version__, "h5py": h5py.__version__}
    for mod in ("clarabel", "cvxopt"):
        try:
            out[mod] = __import__(mod).__version__
        except (ImportError, AttributeError):
            out[mod] = "n/a"
    return out


# --------------------------------------------------------------------------- write


def _attr_bytes(v) -> bytes:
    """Canonical bytes of an HDF5 attribute value (type tag, shape, content)."""
    if isinstance(v, bytes):
        return b"b:" + v
    if isinstance(v, str):
        return b"s:" + v.encode("utf-8")
    a = np.asarray(v)
    if a.dtype.kind in "OUS":  # arrays of strings
        return b"S:" + json.dumps([str(x) for x in a.ravel()]).encode() + str(a.shape).encode()
    return f"{a.dtype.str}{a.shape}:".encode() + np.ascontiguousarray(a).tobytes()


def _digest(f: h5py.File) -> str:
    """SHA-256 over every dataset (name, dtype, shape, bytes) and every attribute (of the
    file, its groups and datasets), except the root ``content_sha256`` itself."""
    h = hashlib.sha256()

    def attrs(prefix: str, obj) -> None:
        for k in sorted(obj.attrs):
            if prefix == "/" and k == "content_sha256":
                continue
            h.update(f"@{prefix}:{k}=".encode())
            h.update(_attr_bytes(obj.attrs[k]))

    attrs("/", f)

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            a = np.ascontiguousarray(obj[()])
            h.update(f"D{name}:{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
        attrs(name, obj)

    f.visititems(visit)
    return h.hexdigest()


def _stack(arrs, shape) -> np.ndarray:
    return np.array(arrs, dtype=float) if len(arrs) else np.zeros((0,) + shape)


def write_controller(path: Path, design, *, key: str, verification: dict | None = None,
                     built_for: dict | None = None) -> Path:
    """Write a :class:`wtftc.lpv.design.Design` atomically to ``path``."""
    from wtftc.lpv.model import (
        PARAM_NAMES,
        PARAM_UNITS,
        STATE_NAMES,
        STATE_UNITS,
        W_NAMES,
        Y_NAMES,
        Y_UNITS,
        Z_NAMES,
    )
    from wtftc.lpv.synthesis import vertices

    model, res = design.model, design.result
    plant = model.plant
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".h5.tmp", dir=path.parent)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as f:
            measured = np.array([True] * plant.n_theta + [False] * plant.n_delta)
            a = f.attrs
            a["format"] = "wtftc-lpv-controller"
            a["format_version"] = FORMAT_VERSION
            a["name"] = design.name
            a["fault_tolerance"] = design.fault_tolerance
            a["cache_key"] = key
            a["code_version"] = code_version()
            a["git_sha"] = _git_sha()
            a["created"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
            a["gamma"] = res.gamma
            a["gamma_opt"] = res.gamma_opt
            a["status"] = res.status
            a["solver"] = res.settings.name
            a["solver_options"] = json.dumps(res.settings.options)
            a["solver_settings"] = json.dumps(res.settings.model_dump(mode="json"))
            a["versions"] = json.dumps(_versions())
            a["lyapunov_X"] = res.structure.X
            a["lyapunov_Y"] = res.structure.Y
            a["needs_theta_dot"] = bool(res.needs_theta_dot)
            a["multiconvexity"] = res.settings.multiconvexity
            a["margin"] = res.settings.margin
            a["norm_bound"] = res.settings.norm_bound
            a["cond_I_minus_XY"] = res.cond_IXY
            a["cond_I_minus_XY_before_resolve"] = res.cond_IXY_before
            a["conditioning_used"] = bool(res.conditioning_used)
            a["lmi_sizes"] = json.dumps(res.lmi_sizes)
            a["solves"] = json.dumps([s.__dict__ for s in res.solves], default=str)
            a["verification"] = json.dumps(verification or {}, default=str)
            for k, v in getattr(design, "attrs", {}).items():  # PFTC: gamma_f, delta_nominal, delta_fault, pftc
                a[k] = v
            for k, v in (built_for or {}).items():  # what it was built for (turbine, config)
                a[k] = v
            g = f.create_group("parameters")
            names = list(PARAM_NAMES[: plant.n_theta + plant.n_delta])
            g.attrs["names"] = json.dumps(names)
            g.attrs["units"] = json.dumps(list(PARAM_UNITS[: len(names)]))
            g["range"] = np.array(model.ranges, float)
            g["rate"] = np.array(model.rates, float)
            g["measured"] = measured
            g.attrs["normalisation"] = "p_tilde = (p - centre)/half_width, in [-1, 1]"
            p = f.create_group("plant")
            p.attrs["form"] = "(11) in synthesis coordinates; normalised parameters; D22 = 0"
            for k in ("A0", "B1_0", "B2", "C1_0", "C2", "D11_0", "D12", "D21"):
                p[k] = getattr(plant, k)
            p["A_theta"] = _stack(plant.A_theta, plant.A0.shape)
            p["B1_theta"] = _stack(plant.B1_theta, plant.B1_0.shape)
            p["C1_theta"] = _stack(plant.C1_theta, plant.C1_0.shape)
            p["D11_theta"] = _stack(plant.D11_theta, plant.D11_0.shape)
            p["A_delta"] = _stack(plant.A_delta, plant.A0.shape)
            p["theta_box"] = np.array(plant.theta_box, float).reshape(-1, 2)
            p["theta_rate"] = np.array(plant.theta_rate, float).reshape(-1, 2)
            p["delta_box"] = np.array(plant.delta_box, float).reshape(-1, 2)
            vx = vertices(plant.theta_box)
            vg = p.create_group("vertices")
            vg["theta"] = np.array(vx, float)
            mats = [plant.matrices(v) for v in vx]
            for i, k in enumerate(("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")):
                vg[k] = np.array([m[i] for m in mats])
            s = f.create_group("solution")
            s.attrs["meaning"] = "Theorem 2 unknowns: c0 + sum_i theta_i*c[i] (normalised theta)"
            for k, v in res.values.items():
                s[k] = v
            sc = f.create_group("scaling")
            sc.attrs["meaning"] = "x_phys = T*x, u_phys = T_u*u, y_phys = T_y*y (diagonals)"
            sc["T"] = model.T
            sc["T_u"] = model.T_u
            sc["T_y"] = model.T_y
            sc.attrs["state_names"] = json.dumps(list(STATE_NAMES))
            sc.attrs["state_units"] = json.dumps(list(STATE_UNITS))
            sc.attrs["w_names"] = json.dumps(list(W_NAMES))
            sc.attrs["z_names"] = json.dumps(list(Z_NAMES))
            sc.attrs["y_names"] = json.dumps(list(Y_NAMES))
            sc.attrs["y_units"] = json.dumps(list(Y_UNITS))
            sc.attrs["u_names"] = json.dumps(["beta_ref"])
            sc.attrs["u_units"] = json.dumps(["rad"])
            t = f.create_group("trajectory")
            t["v"] = model.trajectory["v"]
            t["beta"] = model.trajectory["beta"]
            t.attrs["omega_g_nom"] = model.operating["omega_g"]
            t.attrs["omega_r_nom"] = model.operating["omega_r"]
            t.attrs["T_g"] = model.operating["T_g"]
            m = f.create_group("model")
            m.attrs["fit"] = json.dumps(model.fit)
            m.attrs["weights"] = json.dumps(model.weights.model_dump(mode="json"))
            f.attrs["content_sha256"] = _digest(f)
        os.chmod(tmp, 0o644)  # mkstemp creates 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _atomic_copy(src: Path, dst: Path) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{dst.stem}.", suffix=".h5.tmp", dir=dst.parent)
    os.close(fd)
    try:
        Path(tmp).write_bytes(Path(src).read_bytes())
        os.chmod(tmp, 0o644)
        os.replace(tmp, dst)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# --------------------------------------------------------------------------- read


def check_file(path: Path, key: str | None = None) -> None:
    """Raise :class:`CacheError` when ``path`` is unreadable, corrupt or (with ``key``) mismatched."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != "wtftc-lpv-controller":
                raise CacheError(f"{path}: not a wtftc controller file")
            if int(f.attrs.get("format_version", -1)) != FORMAT_VERSION:
                raise CacheError(f"{path}: format version {f.attrs.get('format_version')} != {FORMAT_VERSION}")
            if f.attrs.get("content_sha256") != _digest(f):
                raise CacheError(f"{path}: content checksum mismatch (corrupted)")
            if key is not None and f.attrs.get("cache_key") != key:
                raise CacheError(f"{path}: built for another config or code version")
    except CacheError:
        raise
    except Exception as exc:  # h5py raises OSError/KeyError/... on damaged files
        raise CacheError(f"{path}: unreadable ({type(exc).__name__}: {exc})") from None


@dataclass(frozen=True)
class Parameter:
    """One scheduling parameter: physical range and rate, measured or not."""

    name: str
    unit: str
    range: tuple[float, float]
    rate: tuple[float, float]
    measured: bool


class LoadedController:
    """A synthesised LPV controller read from an HDF5 file (see ``docs/cache-format.md``).

    Matrices are in the synthesis coordinates (scaled states, normalised
    parameters); :attr:`scaling` maps them to SI.
    """

    def __init__(self, path: Path):
        from wtftc.lpv.synthesis import AffinePlant

        self.path = Path(path)
        check_file(self.path)
        with h5py.File(self.path, "r") as f:
            self.attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
            g = f["parameters"]
            names = json.loads(g.attrs["names"])
            units = json.loads(g.attrs["units"])
            rng, rate, meas = g["range"][()], g["rate"][()], g["measured"][()]
            self.parameters = tuple(
                Parameter(n, u, (float(r[0]), float(r[1])), (float(q[0]), float(q[1])), bool(m))
                for n, u, r, q, m in zip(names, units, rng, rate, meas, strict=True)
            )
            p = f["plant"]

            def tup(k):
                return tuple(np.array(x) for x in p[k][()])

            self.plant = AffinePlant(
                A0=p["A0"][()], B1_0=p["B1_0"][()], B2=p["B2"][()], C1_0=p["C1_0"][()], C2=p["C2"][()],
                D11_0=p["D11_0"][()], D12=p["D12"][()], D21=p["D21"][()],
                A_theta=tup("A_theta"), B1_theta=tup("B1_theta"), C1_theta=tup("C1_theta"),
                D11_theta=tup("D11_theta"), A_delta=tup("A_delta"),
                theta_box=tuple(map(tuple, p["theta_box"][()])), theta_rate=tuple(map(tuple, p["theta_rate"][()])),
                delta_box=tuple(map(tuple, p["delta_box"][()])),
            )
            self.solution = {k: f["solution"][k][()] for k in f["solution"]}
            sc = f["scaling"]
            self.scaling = {k: sc[k][()] for k in ("T", "T_u", "T_y")}
            self.scaling.update({k: json.loads(v) for k, v in sc.attrs.items() if k != "meaning"})
            t = f["trajectory"]
            self.trajectory = {"v": t["v"][()], "beta": t["beta"][()]}
            self.trajectory.update({k: float(v) for k, v in t.attrs.items()})
            self.fit = json.loads(f["model"].attrs["fit"])
            self.weights = json.loads(f["model"].attrs["weights"])
        self.verification = json.loads(self.attrs.get("verification", "{}"))

    # ----------------------------------------------------------------- API
    @property
    def name(self) -> str:
        """Controller name."""
        return str(self.attrs["name"])

    @property
    def gamma(self) -> float:
        """Guaranteed induced L2 bound of the stored controller (all parameters)."""
        return float(self.attrs["gamma"])

    def gamma_at(self, p: dict) -> float:
        """Guaranteed bound at ``p``: constant for the AFTC; gamma(Delta) for the PFTC.

        PFTC: affine in the unmeasured omega_n^2 between gamma_n (attr ``gamma``) at
        ``delta_nominal`` and ``gamma_f`` at ``delta_fault`` (see ``docs/pftc.md``).
        """
        self._split(p)
        if "gamma_f" not in self.attrs:
            return self.gamma
        from wtftc.lpv.pftc import ReliableGamma

        (name,) = [q.name for q in self.parameters if not q.measured]
        rg = ReliableGamma(float(self.attrs["delta_nominal"]), float(self.attrs["delta_fault"]), self.gamma,
                           float(self.attrs["gamma_f"]))
        return float(rg.gamma_at(float(p[name])))

    def _split(self, p: dict) -> tuple[list[float], list[float]]:
        missing = [q.name for q in self.parameters if q.name not in p]
        if missing:
            raise KeyError(f"parameter(s) missing: {', '.join(missing)} (expected {[q.name for q in self.parameters]})")
        th, de = [], []
        for q in self.parameters:
            lo, hi = q.range
            x = (float(p[q.name]) - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
            (th if q.measured else de).append(x)
        return th, de

    def generalized_plant(self, p: dict) -> tuple[np.ndarray, ...]:
        """Continuous-time ``(A, B1, B2, C1, C2, D11, D12, D21)`` used in synthesis at ``p``."""
        th, de = self._split(p)
        return self.plant.matrices(th, de)

    def controller(self, p: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Continuous-time ``(Ac, Bc, Cc, Dc)`` at the measured entries of ``p``, by (24)."""
        from wtftc.lpv.realize import controller_matrices

        th = []
        for q in self.parameters:
            if q.measured:
                if q.name not in p:
                    raise KeyError(f"measured parameter '{q.name}' missing")
                lo, hi = q.range
                th.append((float(p[q.name]) - 0.5 * (lo + hi)) / (0.5 * (hi - lo)))
        A = self.plant.A(th, (0.0,) * self.plant.n_delta)
        return controller_matrices(self.solution, A, self.plant.B2, self.plant.C2, th)

    def __repr__(self) -> str:
        return f"LoadedController({self.name!r}, gamma={self.gamma:.4g}, path='{self.path}')"


def load_controller(path) -> LoadedController:
    """Load a synthesised controller (e.g. ``results/controllers/aftc.h5``)."""
    return LoadedController(Path(path))


# --------------------------------------------------------------------------- ensure


def _sha_json(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def turbine_tag(turbine) -> str:
    """Short name of a turbine for file names: its preset name when it is that preset as
    shipped (``sloth2010``), else ``<name>-<sha8>`` of its resolved parameters."""
    from wtftc.config import load_turbine

    name = str(getattr(turbine, "name", "turbine"))
    try:
        same = load_turbine(name) == turbine
    except Exception:  # noqa: BLE001 - not a preset name
        same = False
    return name if same else f"{name}-{_sha_json(turbine.model_dump(mode='json'))[:8]}"


def stable_path(name: str, root: Path | None = None, turbine=None) -> Path:
    """The stable file of controller ``name`` built for ``turbine`` under ``root``.

    ``results/controllers/<name>.h5`` for the default turbine (or ``turbine``
    None), ``results/controllers/<name>@<turbine_tag>.h5`` for any other.

    Raises
    ------
    ConfigError
        ``name`` is not a safe file name (it could leave the folder).
    """
    from wtftc.config import name_problem
    from wtftc.errors import ConfigError

    why = name_problem(name)
    if why is not None:
        raise ConfigError([f"controller name: {why}"])
    tag = None if turbine is None else turbine_tag(turbine)
    file = f"{name}.h5" if tag in (None, DEFAULT_TURBINE) else f"{name}@{tag}.h5"
    return Path(root or ".") / "results" / "controllers" / file


def _built_for(cfg, turbine) -> dict:
    return {
        "turbine_name": str(getattr(turbine, "name", "")),
        "turbine_tag": turbine_tag(turbine),
        "turbine_sha256": _sha_json(turbine.model_dump(mode="json")),
        "controller_config_sha256": _sha_json(cfg.model_dump(mode="json")),
    }


def _why_stale(path: Path, cfg, turbine, key: str) -> str:
    """Why the file at ``path`` is not the controller for (cfg, turbine, code): one phrase."""
    try:
        with h5py.File(path, "r") as f:
            a = dict(f.attrs)
    except Exception:  # noqa: BLE001
        return "the stable file is unreadable"
    want = _built_for(cfg, turbine)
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


def ensure_controller(cfg, turbine, *, root: Path | None = None, force: bool = False, verify_fn=None,
                      progress=None) -> EnsureResult:
    """Return the cached controller for ``cfg``, synthesising (and verifying) it if needed.

    ``verify_fn(tmp_path) -> dict`` must return a report with ``all_passed``
    (certificate and implementability, :func:`wtftc.lpv.verify.verify_file`; a
    report with only ``passed`` is read as that); a failed verification raises
    :class:`wtftc.lpv.design.SynthesisFailed` and nothing is cached. ``progress``
    reaches :func:`wtftc.lpv.design.design_controller` (the PFTC's steps).
    """
    from filelock import FileLock

    from wtftc.lpv.design import SynthesisFailed, design_controller
    from wtftc.turbine.aero import load_surface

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
                    _atomic_copy(entry, out)
                else:
                    try:
                        check_file(out, key)
                    except CacheError as exc:
                        _atomic_copy(entry, out)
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
        design = design_controller(cfg, turbine, load_surface(turbine.aerodynamics), progress=progress)
        built_for = _built_for(cfg, turbine)
        report = None
        if verify_fn is not None:
            fd, tmp = tempfile.mkstemp(prefix=".verify.", suffix=".h5", dir=cdir)
            os.close(fd)
            try:
                write_controller(Path(tmp), design, key=key, built_for=built_for)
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
        write_controller(entry, design, key=key, verification=report, built_for=built_for)
        _atomic_copy(entry, out)
        return EnsureResult(out, entry, key, True, notes, report)


def _file_key(path: Path) -> str | None:
    try:
        with h5py.File(path, "r") as f:
            return str(f.attrs.get("cache_key"))
    except Exception:  # noqa: BLE001
        return None


def _finite(x: float) -> bool:
    return math.isfinite(x)
