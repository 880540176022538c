"""Small content-addressed JSON records (issue 17): results that are costly to recompute but cheap to key.

A record is ``{"format": F, "key": K, "value": V}`` in one JSON file. :func:`read_record`
returns V only when both the format and the key match (anything else, a missing or
unreadable file included, is None: the caller recomputes); :func:`write_record` writes
atomically (a temporary file renamed) and treats a folder that cannot be written as no
error. Floats read back bit-identical: JSON writes their shortest round-trip form.
Used for the torque law's optimal gain (:func:`wtftc.control.torque.stored_optimal_gain`)
and the packed fault estimator (:func:`wtftc.sim.factory.stored_fault_estimator_params`).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["code_digest", "read_record", "write_record"]


@functools.cache
def code_digest(names: tuple[str, ...]) -> str:
    """sha256 [hex] of the package's ``.py`` files named by ``names`` (files or folders, :func:`wtftc._jit.hash_sources`)."""
    from wtftc._jit import hash_sources

    h = hashlib.sha256()
    hash_sources(h, names, suffixes=(".py",))
    return h.hexdigest()


def read_record(path: Path, key: str, fmt: int) -> Any | None:
    """The value stored in ``path`` under ``key`` and format ``fmt``, else None."""
    try:
        doc = json.loads(Path(path).read_text())
        if isinstance(doc, dict) and doc.get("format") == fmt and doc.get("key") == key and "value" in doc:
            return doc["value"]
    except (OSError, ValueError):
        pass
    return None


def write_record(path: Path, key: str, fmt: int, value: Any) -> None:
    """Store ``value`` (JSON-serialisable) under ``key`` in ``path``, atomically; an unwritable folder is ignored."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            json.dump({"format": fmt, "key": key, "value": value}, fh)
        os.replace(tmp, path)
    except OSError:
        pass
