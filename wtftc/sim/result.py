"""The result of one simulation run: series, metrics, and views (pandas, xarray, a figure)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["SimResult", "STATUS_REASONS", "SERIES", "read_case"]

#: Stored series: name -> (unit, per blade). The units are those of the case files (CF ``units``).
SERIES: dict[str, tuple[str, bool]] = {
    "omega_g": ("rad/s", False),
    "omega_r": ("rad/s", False),
    "beta": ("rad", True),
    "beta_meas": ("rad", True),
    "beta_ref": ("rad", True),
    "T_g": ("N m", False),
    "P_g": ("W", False),
    "v_eff": ("m/s", False),
    "v_hat": ("m/s", False),
    "tower_x": ("m", False),
    "theta_f_true": ("rad^2/s^2", False),
    "theta_f_hat": ("rad^2/s^2", False),
}

# kernel status codes -> reason text (0 is "ok")
STATUS_REASONS = {
    0: "",
    1: "NaN or Inf in the plant state",
    2: "overspeed: generator speed above 1.5x rated",
    3: "tip-speed ratio left the Cp surface's range",
    4: "pitch angle left the Cp surface's range",
    5: "non-positive relative wind or rotor speed",
}


@dataclass
class SimResult:
    """Decimated time series, full-rate metric integrals and the run status.

    Series have one row per stored sample (every ``decimation``-th control
    sample, starting at t = 0); per-blade series are (n, 3).

    Attributes
    ----------
    t : time [s]
    omega_g, omega_r : generator and rotor speed [rad/s] (true)
    beta : pitch angle per blade [rad] (true)
    beta_meas : measured pitch per blade [rad] (with noise)
    beta_ref : pitch reference per blade sent by the controller [rad]
    T_g : generator torque [N m]; P_g : generator power eta_g*omega_g*T_g [W], (8)
    v_eff : rotor-effective wind, mean of the three blade winds [m/s]
    tower_x : tower-top fore-aft displacement [m]
    theta_f_true : mean over the blades of omega_n^2 [rad^2/s^2]
    v_hat : the LPV controller's wind estimate [m/s] (None without a wind estimator)
    theta_f_hat : the omega_n^2 the LPV controller scheduled on [rad^2/s^2] (None for the PI)
    ise_omega_g : integral of (omega_g - omega_g,nom)^2 dt over the run [rad^2/s]
    ise_beta_dot : integral of the blade-mean true pitch rate squared [deg^2/s]
    status : "ok" or "diverged"; t_end : time the run ended [s]; reason : why
    wall_time, kernel_time : seconds for the whole call / the compiled loop
    """

    t: np.ndarray
    omega_g: np.ndarray
    omega_r: np.ndarray
    beta: np.ndarray
    beta_meas: np.ndarray
    beta_ref: np.ndarray
    T_g: np.ndarray
    P_g: np.ndarray
    v_eff: np.ndarray
    tower_x: np.ndarray
    theta_f_true: np.ndarray
    ise_omega_g: float
    ise_beta_dot: float
    status: str
    t_end: float
    reason: str
    wall_time: float
    kernel_time: float
    info: dict = field(default_factory=dict)
    v_hat: np.ndarray | None = None
    theta_f_hat: np.ndarray | None = None

    def __repr__(self) -> str:
        name = self.info.get("controller", "?")
        why = f", reason={self.reason!r}" if self.reason else ""
        return (f"SimResult(controller={name!r}, status={self.status!r}{why}, t_end={self.t_end:g} s, "
                f"{self.t.size} samples, ise_omega_g={self.ise_omega_g:.6g} rad^2/s, "
                f"ise_beta_dot={self.ise_beta_dot:.6g} deg^2/s)")

    def series(self) -> dict[str, np.ndarray]:
        """The stored series that this run has (name -> array; per-blade ones are (n, 3))."""
        out = {}
        for name in SERIES:
            v = getattr(self, name, None)
            if v is not None and np.asarray(v).shape[:1] == self.t.shape:
                out[name] = np.asarray(v)
        return out

    def to_pandas(self):
        """The series as a ``pandas.DataFrame`` indexed by ``t`` [s].

        Per-blade series become three columns ``<name>_1 .. <name>_3``;
        ``df.attrs["units"]`` maps every column (and ``t``) to its unit.
        """
        import pandas as pd

        cols: dict[str, np.ndarray] = {}
        units = {"t": "s"}
        for name, arr in self.series().items():
            unit = SERIES[name][0]
            if arr.ndim == 2:
                for i in range(arr.shape[1]):
                    cols[f"{name}_{i + 1}"] = arr[:, i]
                    units[f"{name}_{i + 1}"] = unit
            else:
                cols[name] = arr
                units[name] = unit
        df = pd.DataFrame(cols, index=pd.Index(self.t, name="t"))
        df.attrs["units"] = units
        df.attrs["status"] = self.status
        return df

    def to_xarray(self):
        """The series as an ``xarray.Dataset`` on the coordinates ``t`` [s] and ``blade``.

        Every variable has a CF ``units`` attribute; the metrics and the status
        are dataset attributes. Needs xarray: ``pip install 'wtftc[xarray]'``.
        """
        try:
            import xarray as xr
        except ImportError as exc:
            raise ImportError(
                "SimResult.to_xarray needs xarray, which wtftc does not install by default: "
                "pip install 'wtftc[xarray]' (or pip install xarray)", name="xarray",
            ) from exc
        data = {}
        for name, arr in self.series().items():
            dims = ("t", "blade") if arr.ndim == 2 else ("t",)
            data[name] = (dims, arr, {"units": SERIES[name][0]})
        ds = xr.Dataset(
            data,
            coords={"t": ("t", self.t, {"units": "s", "standard_name": "time"}),
                    "blade": ("blade", np.arange(1, 4), {"long_name": "blade number"})},
        )
        ds.attrs.update(status=self.status, reason=self.reason, t_end_s=self.t_end,
                        ise_omega_g_rad2_s=self.ise_omega_g, ise_beta_dot_deg2_s=self.ise_beta_dot,
                        controller=str(self.info.get("controller", "")))
        return ds

    def plot(self, *, t_max: float | None = None, title: str | None = None, path: str | Path | None = None):
        """Generator speed, pitch and wind against time; returns the matplotlib figure.

        With ``path``, the figure is also saved there (format from the suffix).
        The wind panel shows the estimate ``v_hat`` and the scheduled
        ``theta_f_hat`` when the run has them.
        """
        from wtftc.plots import plot_run

        return plot_run(self, t_max=t_max, title=title, path=path)

    @property
    def ok(self) -> bool:
        """True when the run reached its end without diverging."""
        return self.status == "ok"

    def metrics(self) -> dict[str, float]:
        """The Table I integrals as a dict."""
        return {"ise_omega_g": self.ise_omega_g, "ise_beta_dot": self.ise_beta_dot}


def read_case(path: str | Path) -> SimResult:
    """Read a stored case file (``results/<study>/cases/<case_id>.h5``) as a :class:`SimResult`.

    Reads files with the CF ``units`` attribute and the older ones with ``unit``
    (and without ``v_hat``/``theta_f_hat``); a series whose unit differs from
    :data:`SERIES` raises ``ValueError``.
    """
    import h5py

    arrays: dict[str, np.ndarray | None] = {}
    with h5py.File(path, "r") as f:
        for name in ("t", *SERIES):
            if name not in f:
                arrays[name] = None
                continue
            ds = f[name]
            unit = ds.attrs.get("units", ds.attrs.get("unit"))
            unit = unit.decode() if isinstance(unit, bytes) else unit
            want = "s" if name == "t" else SERIES[name][0]
            if unit is not None and str(unit) != want:
                raise ValueError(f"{path}: {name} is in {unit!r}, expected {want!r}")
            arrays[name] = ds[()]
        a = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
    info = json.loads(a.get("controller_info_json", "{}"))
    info["controller"] = a.get("controller", info.get("controller", ""))
    t = arrays.pop("t")
    if t is None:
        raise ValueError(f"{path}: no time series 't' (a failed case?)")
    return SimResult(
        t=t, **{k: arrays[k] for k in SERIES if k not in ("v_hat", "theta_f_hat")},
        ise_omega_g=float(a.get("ise_omega_g", np.nan)), ise_beta_dot=float(a.get("ise_beta_dot", np.nan)),
        status=str(a.get("status", "")), t_end=float(a.get("simulated_time", t[-1] if t.size else 0.0)),
        reason=str(a.get("reason", "") or ""), wall_time=float(a.get("wall_time", np.nan)),
        kernel_time=float(a.get("kernel_time", np.nan)), info=info,
        v_hat=arrays.get("v_hat"), theta_f_hat=arrays.get("theta_f_hat"),
    )
