"""wtftc: design, verify and compare fault-tolerant LPV controllers for wind turbines.

Reproduces and extends C. Sloth, T. Esbensen and J. Stoustrup, "Active and
passive fault-tolerant LPV control of wind turbines", ACC 2010.

The Python API (``simulate``, ``run_study``, ``load_results``, ``read_controller``, the
config loaders) is imported lazily, so ``import wtftc`` stays fast; its overview and
doctested examples are in :mod:`wtftc.api`.
"""

from importlib.metadata import PackageNotFoundError, version

from wtftc import _jit  # noqa: F401  (sets the numba cache folder first)

try:
    __version__ = version("wtftc")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

#: Lazily exported names -> the module that defines them.
_API = {
    "simulate": "wtftc.api",
    "run_study": "wtftc.api",
    "load_results": "wtftc.api",
    "read_controller": "wtftc.api",
    "load_scenario": "wtftc.api",
    "load_turbine": "wtftc.api",
    "load_study": "wtftc.api",
    "load_controller_config": "wtftc.api",
    "read_case": "wtftc.sim.result",
    "Run": "wtftc.api",
    "StudyRun": "wtftc.api",
    "Controller": "wtftc.api",
    "Metric": "wtftc.api",
    "SimResult": "wtftc.sim.result",
    "ConfigError": "wtftc.errors",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    """Lazy exports (see :data:`_API`); ``load_controller`` is a deprecated alias of ``read_controller``."""
    if name == "load_controller":  # deprecated in 0.2, removed in 0.3
        from wtftc.api import deprecated_load_controller

        return deprecated_load_controller
    mod = _API.get(name)
    if mod is None:
        raise AttributeError(f"module 'wtftc' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(mod), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
