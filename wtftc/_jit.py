"""Numba JIT settings shared by every compiled kernel.

Numba's on-disk cache (``cache=True``) checks only the timestamp of the file
that holds a function, not of the modules it calls. A kernel cached against
an old controller module would silently run stale code. So the cache folder
is keyed by a hash of the whole package source: any change to any module
gives a fresh cache, and an unchanged tree reuses it across processes.

The folder is ``$WTFTC_CACHE_DIR/numba/<hash>`` (default
``~/.cache/wtftc/numba/<hash>``). Set ``NUMBA_CACHE_DIR`` yourself to
override it.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

_PKG = Path(__file__).resolve().parent


def hash_sources(h, names, *, suffixes: tuple[str, ...] | None = None) -> None:
    """Feed ``h`` (a hashlib object) with the package files named by ``names``.

    Each name is a file or folder relative to the package; a folder means all
    files below it, sorted. Each file adds its package-relative POSIX path and
    its bytes; ``__pycache__`` is skipped, and with ``suffixes`` only files
    with one of those suffixes count. The one mechanism behind the numba cache
    folder, the controller cache key and the case records' model hash.
    """
    for name in names:
        p = _PKG / name
        files = sorted(p.rglob("*")) if p.is_dir() else [p]
        for f in files:
            if not f.is_file() or "__pycache__" in f.parts or (suffixes and f.suffix not in suffixes):
                continue
            h.update(f.relative_to(_PKG).as_posix().encode())
            h.update(f.read_bytes())


def source_hash() -> str:
    """SHA-256 (first 16 hex digits) of every ``.py`` file in the package [-]."""
    h = hashlib.sha256()
    hash_sources(h, ["."], suffixes=(".py",))
    return h.hexdigest()[:16]


def cache_root() -> Path:
    """Root of wtftc's on-disk caches (numba, controllers) [path]."""
    env = os.environ.get("WTFTC_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "wtftc"


def configure_numba_cache() -> None:
    """Point numba's cache at a source-hash keyed folder (before any njit runs)."""
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    d = cache_root() / "numba" / source_hash()
    os.environ["NUMBA_CACHE_DIR"] = str(d)
    _cfg = sys.modules.get("numba.core.config")
    if _cfg is not None:  # numba imported before wtftc: its config is read when a cache is made
        _cfg.CACHE_DIR = str(d)


configure_numba_cache()
