"""The result of one simulation run."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SimResult", "STATUS_REASONS"]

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

    @property
    def ok(self) -> bool:
        """True when the run reached its end without diverging."""
        return self.status == "ok"

    def metrics(self) -> dict[str, float]:
        """The Table I integrals as a dict."""
        return {"ise_omega_g": self.ise_omega_g, "ise_beta_dot": self.ise_beta_dot}
