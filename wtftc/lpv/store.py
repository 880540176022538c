"""HDF5 file format of a synthesised LPV controller: write, check, checksum.

The layout is documented in ``docs/cache-format.md``. This module is the file
format only: where files live and when they are rebuilt is
:mod:`wtftc.cache`; reading one back as a domain object is
:mod:`wtftc.lpv.controller`.

- Writes are atomic: a temp file in the same folder, then ``os.replace``.
- Every file carries ``content_sha256`` over its datasets *and* every
  attribute (a changed ``trajectory.omega_g_nom`` changes the result, so it
  is covered); :func:`check_file` detects a truncated, corrupted or
  mismatched (other key, other format) file.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from wtftc.errors import UsageError

__all__ = [
    "FORMAT_VERSION",
    "CacheWarning",
    "CacheError",
    "code_version",
    "write_controller",
    "check_file",
    "atomic_copy",
    "file_key",
]

FORMAT_VERSION = 2  # 2: content_sha256 covers the attributes too
#: The sources that shape a controller's matrices: the model, the settings, the SDPs and the
#: plant data. Not the independent check (lpv/verify.py), the services (cache.py, commands.py)
#: or this module (its file layout is FORMAT_VERSION, part of the key): editing those must not
#: re-run a synthesis of minutes that would give the same numbers.
_SOURCES = ("lpv/model.py", "lpv/plant.py", "lpv/settings.py", "lpv/synthesis.py", "lpv/ipm.py", "lpv/pftc.py",
            "lpv/design.py", "lpv/realize.py", "turbine", "params.py", "data")


class CacheWarning(UserWarning):
    """A cache file was unusable and will be rebuilt."""


class CacheError(UsageError):
    """A cache file cannot be read (truncated, corrupt, wrong format, foreign).

    A :class:`wtftc.errors.UsageError`: given to ``wtftc verify`` it is the user's
    file that is wrong (exit 2, the file named), not wtftc."""


# --------------------------------------------------------------------------- metadata


def code_version() -> str:
    """SHA-256 (16 hex) of the package version and the sources that shape a controller."""
    import wtftc
    from wtftc._jit import hash_sources

    h = hashlib.sha256(wtftc.__version__.encode())
    hash_sources(h, _SOURCES, suffixes=(".py", ".npz", ".csv"))
    return h.hexdigest()[:16]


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
        TOWER_STATE_NAMES,
        TOWER_STATE_UNITS,
        W_NAMES,
        Y_NAMES,
        Y_UNITS,
        Z_NAMES,
    )
    from wtftc.lpv.plant import vertices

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
            sc.attrs["state_names"] = json.dumps(list(model.state_names))
            units = dict(zip(STATE_NAMES + TOWER_STATE_NAMES, STATE_UNITS + TOWER_STATE_UNITS, strict=True))
            sc.attrs["state_units"] = json.dumps([units[n] for n in model.state_names])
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


def atomic_copy(src: Path, dst: Path) -> None:
    """Copy ``src`` to ``dst`` atomically (a temp file beside ``dst``, then ``os.replace``)."""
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


#: Files whose checksum this process has recomputed and found right: (path, device, inode,
#: mtime [ns], size) -> content_sha256. A planning step checks each controller file three
#: times (cache entry, stable copy, load); the digest (~30 ms) is recomputed only when the
#: file's identity or modification time changed (issue 17).
_VERIFIED: dict[tuple, str] = {}


def _stat_key(path: Path) -> tuple:
    st = path.stat()
    return (str(path.resolve()), st.st_dev, st.st_ino, st.st_mtime_ns, st.st_size)


def check_file(path: Path, key: str | None = None) -> None:
    """Raise :class:`CacheError` when ``path`` is unreadable, corrupt or (with ``key``) mismatched."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != "wtftc-lpv-controller":
                raise CacheError(f"{path}: not a wtftc controller file")
            if int(f.attrs.get("format_version", -1)) != FORMAT_VERSION:
                raise CacheError(f"{path}: format version {f.attrs.get('format_version')} != {FORMAT_VERSION}")
            stored = f.attrs.get("content_sha256")
            sk = _stat_key(path)
            if _VERIFIED.get(sk) != stored:
                if stored != _digest(f):
                    raise CacheError(f"{path}: content checksum mismatch (corrupted)")
                _VERIFIED[sk] = stored
            if key is not None and f.attrs.get("cache_key") != key:
                raise CacheError(f"{path}: built for another config or code version")
    except CacheError:
        raise
    except Exception as exc:  # h5py raises OSError/KeyError/... on damaged files
        raise CacheError(f"{path}: unreadable ({type(exc).__name__}: {exc})") from None


def file_key(path: Path) -> str | None:
    """The ``cache_key`` attribute of a controller file, or None when it cannot be read."""
    try:
        with h5py.File(path, "r") as f:
            return str(f.attrs.get("cache_key"))
    except Exception:  # noqa: BLE001
        return None
