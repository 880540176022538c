"""Small content-addressed JSON records (issue 17): results that are costly to recompute but cheap to key.

A record is ``{"format": F, "key": K, "value": V}`` in one JSON file. :func:`read_record`
returns V only when both the format and the key match (anything else, a missing or
unreadable file included, is None: the caller recomputes); :func:`write_record` writes
atomically (a temporary file renamed) and treats a folder that cannot be written as no
error. Floats read back bit-identical: JSON writes their shortest round-trip form. Inside
:func:`deferred_writes` the writes are held and made only when the block ends normally, so a
command refused after planning (exit 2) leaves no records behind.
Used for the torque law's optimal gain (:func:`wtftc.control.torque.stored_optimal_gain`)
the packed fault estimator (:func:`wtftc.sim.factory.stored_fault_estimator_params`), the rated
wind (:func:`wtftc.below_rated.rated_wind`) and the reference PI's starting pitch
(:func:`wtftc.control.pi.start_pitch`).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["code_digest", "content_key", "deferred_writes", "exact_float", "kept", "read_record",
           "turbine_surface_key", "write_json", "write_record"]

_PENDING: list[tuple[Path, Any]] | None = None  # writes held by deferred_writes


@functools.cache
def code_digest(names: tuple[str, ...]) -> str:
    """sha256 [hex] of the package's ``.py`` files named by ``names`` (files or folders, :func:`wtftc._jit.hash_sources`)."""
    from wtftc._jit import hash_sources

    h = hashlib.sha256()
    hash_sources(h, names, suffixes=(".py",))
    return h.hexdigest()


def content_key(*parts: str, data: bytes = b"") -> str:
    """Content address [hex, 24 digits]: sha256 of each part followed by a NUL, then ``data``."""
    h = hashlib.sha256()
    for part in parts:
        h.update(part.encode())
        h.update(b"\0")
    h.update(data)
    return h.hexdigest()[:24]


def turbine_surface_key(fmt: int, sources: tuple[str, ...], turbine: Any, surface: Any, *extra: str) -> str:
    """Content address [hex] of a result that depends on a turbine, its Cp surface and the package files
    ``sources`` (:func:`code_digest`): the format, ``extra`` (e.g. a wind speed's repr), the turbine's JSON,
    the surface's ranges and its packed data. The key of the torque law's optimal gain, the rated wind and
    the reference PI's starting pitch."""
    import numpy as np

    return content_key(f"format {fmt}", *extra, turbine.model_dump_json(),
                       repr((surface.lambda_range, surface.beta_range)), code_digest(sources),
                       data=np.ascontiguousarray(surface.packed, dtype=np.float64).tobytes())


def read_record(path: Path, key: str, fmt: int) -> Any | None:
    """The value stored in ``path`` under ``key`` and format ``fmt``, else None."""
    try:
        doc = json.loads(Path(path).read_text())
        if isinstance(doc, dict) and doc.get("format") == fmt and doc.get("key") == key and "value" in doc:
            return doc["value"]
    except (OSError, ValueError):
        pass
    return None


def kept(path: Path, key: str, fmt: int, compute: Callable[[], Any], parse: Callable[[Any], Any],
         encode: Callable[[Any], Any] = lambda v: v) -> Any:
    """The value stored in ``path`` under ``key`` and ``fmt`` (:func:`read_record`), as ``parse`` reads it;
    else ``compute()``, stored as ``encode`` writes it (:func:`write_record`) and returned as computed.

    ``parse`` raises TypeError or ValueError on a value it does not accept: a missing, unreadable,
    foreign or malformed record is recomputed and rewritten.
    """
    v = read_record(path, key, fmt)
    if v is not None:
        try:
            return parse(v)
        except (TypeError, ValueError):
            pass
    value = compute()
    write_record(path, key, fmt, encode(value))
    return value


def exact_float(v: Any) -> float:
    """``v`` if it is a float (as JSON reads one back, bit-identical), else TypeError (:func:`kept`'s ``parse``)."""
    if not isinstance(v, float):
        raise TypeError(f"not a float: {v!r}")
    return v


def write_record(path: Path, key: str, fmt: int, value: Any) -> None:
    """Store ``value`` (JSON-serialisable) under ``key`` in ``path`` (:func:`write_json`)."""
    write_json(path, {"format": fmt, "key": key, "value": value})


def write_json(path: Path, doc: Any) -> None:
    """Write ``doc`` as JSON to ``path`` atomically (a temporary file renamed); an unwritable folder is
    ignored. Held until the end of an enclosing :func:`deferred_writes` block."""
    if _PENDING is not None:
        _PENDING.append((Path(path), doc))
        return
    _write_now(Path(path), doc)


def _write_now(path: Path, doc: Any) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            json.dump(doc, fh)
        os.replace(tmp, path)
    except OSError:
        pass


@contextlib.contextmanager
def deferred_writes():
    """Hold every :func:`write_json` inside the block; write them when it ends normally, drop them
    when it raises (the CLI's planning: a refused command writes no records)."""
    global _PENDING
    outer, _PENDING = _PENDING, []
    try:
        yield
    except BaseException:
        _PENDING = outer
        raise
    held, _PENDING = _PENDING, outer
    for path, doc in held:
        write_json(path, doc)
