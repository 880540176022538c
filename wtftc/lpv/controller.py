"""A synthesised LPV controller read back from its file (the domain object).

:class:`LoadedController` holds the matrices in the synthesis coordinates
(scaled states, normalised parameters, :func:`wtftc.lpv.plant.normalize`)
and gives the plant and the controller at any parameter point; the file
format is :mod:`wtftc.lpv.store` (``docs/cache-format.md``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from wtftc.lpv.plant import AffinePlant, normalize
from wtftc.lpv.realize import controller_matrices
from wtftc.lpv.store import check_file

__all__ = ["Parameter", "LoadedController", "load_controller"]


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
            (th if q.measured else de).append(normalize(p[q.name], *q.range))
        return th, de

    def generalized_plant(self, p: dict) -> tuple[np.ndarray, ...]:
        """Continuous-time ``(A, B1, B2, C1, C2, D11, D12, D21)`` used in synthesis at ``p``."""
        th, de = self._split(p)
        return self.plant.matrices(th, de)

    def controller(self, p: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Continuous-time ``(Ac, Bc, Cc, Dc)`` at the measured entries of ``p``, by (24)."""
        th = []
        for q in self.parameters:
            if q.measured:
                if q.name not in p:
                    raise KeyError(f"measured parameter '{q.name}' missing")
                th.append(normalize(p[q.name], *q.range))
        A = self.plant.A(th, (0.0,) * self.plant.n_delta)
        return controller_matrices(self.solution, A, self.plant.B2, self.plant.C2, th)

    def __repr__(self) -> str:
        return f"LoadedController({self.name!r}, gamma={self.gamma:.4g}, path='{self.path}')"


def load_controller(path) -> LoadedController:
    """Load a synthesised controller (e.g. ``results/controllers/aftc.h5``)."""
    return LoadedController(Path(path))
