"""wtftc: design, verify and compare fault-tolerant LPV controllers for wind turbines.

Reproduces and extends C. Sloth, T. Esbensen and J. Stoustrup, "Active and
passive fault-tolerant LPV control of wind turbines", ACC 2010.
"""

from importlib.metadata import PackageNotFoundError, version

from wtftc import _jit  # noqa: F401  (sets the numba cache folder first)

try:
    __version__ = version("wtftc")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__", "load_controller"]


def __getattr__(name: str):
    """Lazy exports: ``wtftc.load_controller`` (HDF5 controller API, :mod:`wtftc.cache`)."""
    if name == "load_controller":
        from wtftc.cache import load_controller

        return load_controller
    raise AttributeError(f"module 'wtftc' has no attribute {name!r}")
