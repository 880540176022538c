"""Settings of the fault estimator (no numba here, so config loading stays light).

The estimator itself is :mod:`wtftc.control.fault_estimator`; see
``docs/diagnosis.md`` for the equations and the measured performance.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from wtftc.params import Frozen

__all__ = ["FaultEstimatorSettings"]


class FaultEstimatorSettings(Frozen):
    """Settings of the fault estimator (units in brackets).

    The defaults were chosen on the pitch-only simulation of
    ``tests/test_fault_estimator.py`` (see ``docs/diagnosis.md``).
    """

    method: Literal["mm", "ekf"] = Field(
        "mm", description="'mm': bank of Kalman filters (multiple-model); 'ekf': augmented-state EKF"
    )
    n_models: int = Field(13, ge=2, le=64, description="number of models in the bank (mm) [-]")
    grid: Literal["alpha", "theta_f", "log_theta_f"] = Field(
        "log_theta_f",
        description="model grid uniform in the fault level alpha, in theta_f = omega_n^2, or in "
        "log(theta_f) (uniform relative spacing) (mm)",
    )
    blades: Literal["joint", "per_blade"] = Field(
        "joint",
        description="'joint': one set of weights from all three blades; 'per_blade': weights per blade, "
        "estimate = mean of the three posterior means (mm)",
    )
    probability_floor: float = Field(
        1e-5, gt=0, lt=0.1, description="lower bound on each posterior weight [-] (mm); must be < 1/n_models"
    )
    process_noise: float = Field(
        1e-4, ge=0, le=1e3,
        description="spectral density q of white pitch-acceleration noise in each filter [rad^2/s^3]",
    )
    measurement_std_deg: float | None = Field(
        None, gt=0, le=10,
        description="pitch measurement noise std the filters assume [deg]; None: the turbine's "
        "measurement.pitch_std_deg (the simulated sensor, paper II-E: 0.2)",
    )
    random_walk: float = Field(
        0.5, ge=0, le=1e6,
        description="spectral density of the theta_f random walk [rad^4/s^5] (ekf); "
        "theta_f std grows by sqrt(random_walk * t)",
    )
    ekf_initial_std: float = Field(
        30.0, gt=0, le=1e4, description="initial std of theta_f [rad^2/s^2] (ekf); start at the fault-free value"
    )
    rate_margin: float = Field(
        0.9, gt=0, le=1.0,
        description="fraction of the pitch rate limit above which a blade's sample is not used for "
        "the fault [-]",
    )
    range_margin_deg: float = Field(
        0.5, ge=0, le=10, description="distance to the pitch range limits below which samples are not used [deg]"
    )
    holdoff_s: float = Field(
        0.3, ge=0, le=60, description="time after a rate/range event during which samples are not used [s]"
    )
    output_time_constant_s: float = Field(
        2.0, ge=0, le=600,
        description="first-order low-pass on the estimate [s] (0: none); the synthesis assumes a frozen "
        "theta_f (rate 0), so the controller should not see sample-to-sample jumps",
    )
    startup_s: float = Field(
        1.0, ge=0, le=600, description="initial time with no fault update (filter transient) [s]"
    )

    @model_validator(mode="after")
    def _check(self) -> FaultEstimatorSettings:
        if self.method == "mm" and self.probability_floor * self.n_models >= 1.0:
            raise ValueError(
                f"probability_floor ({self.probability_floor}) times n_models ({self.n_models}) "
                "must be < 1"
            )
        return self


# --------------------------------------------------------------------------- discretisation
