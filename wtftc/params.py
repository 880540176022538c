"""Frozen, validated parameter objects for the plant, the wind and the scenarios.

Every physical parameter of the simulator lives here, once, with its unit
and its source. The config loader (:mod:`wtftc.config`) composes these
models; the physics modules receive them already validated and never read
raw dicts.

Units are SI inside. Where a key is in another unit at the edge (degrees,
percent, hertz), the unit is in the key name (``rate_limit_deg_s``) and a
property returns the SI value.

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, "Active and passive fault-tolerant
   LPV control of wind turbines", ACC 2010, Sec. II-F.
.. [2] P. F. Odgaard, J. Stoustrup, M. Kinnaert, "Fault tolerant control of
   wind turbines - a benchmark model", IFAC SAFEPROCESS 2009.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = [
    "Frozen",
    "Aerodynamics",
    "DriveTrain",
    "PitchSystem",
    "Converter",
    "Generator",
    "Tower",
    "Measurement",
    "TorqueControl",
    "Turbine",
    "Wind",
    "MeanWind",
    "AirContent",
    "DiagnosisError",
    "Scenario",
]


class Frozen(BaseModel):
    """Base for every parameter object: immutable, strict about unknown keys."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)


# --------------------------------------------------------------------------- turbine


class Aerodynamics(Frozen):
    """Rotor aerodynamics, paper (1)."""

    air_density: float = Field(1.225, gt=0.5, lt=2.0, description="rho [kg/m^3], paper II-F")
    rotor_area: float = Field(10387.0, gt=0, description="A [m^2], paper II-F; R = sqrt(A/pi) = 57.5 m")
    cp_model: str = Field(
        "wtftc",
        description=(
            "Cp/Ct surface: 'wtftc' (the project's smooth surface fitted to the benchmark "
            "table), 'package:<file>' (a Cp_Ct_Cq file shipped in wtftc/data, e.g. "
            "package:Cp_Ct_Cq.NREL5MW.txt from ROSCO 2.10.6) or a path to a Cp_Ct_Cq text file "
            "(pitch vector, TSR vector, Cp, Ct, Cq)"
        ),
    )

    @property
    def radius(self) -> float:
        """Rotor radius R = sqrt(A/pi) [m]."""
        return math.sqrt(self.rotor_area / math.pi)


class DriveTrain(Frozen):
    """Two-mass drive train, paper (2)-(4)."""

    rotor_inertia: float = Field(55e6, gt=0, description="J_r [kg m^2], paper II-F")
    generator_inertia: float = Field(390.0, gt=0, description="J_g [kg m^2], paper II-F")
    torsion_stiffness: float = Field(2.7e9, gt=0, description="K_dt [N m/rad], paper II-F")
    torsion_damping: float = Field(945e3, ge=0, description="B_dt [N m s/rad], paper II-F (benchmark: 775.49)")
    rotor_friction: float = Field(27.8e3, ge=0, description="B_r [N m s/rad], paper II-F (benchmark: 7.11)")
    generator_friction: float = Field(3.034, ge=0, description="B_g [N m s/rad], paper II-F (benchmark: 45.6)")
    gear_ratio: float = Field(95.0, gt=0, description="N_g [-], paper II-F")
    efficiency: float = Field(
        1.0, gt=0, le=1, description="eta_dt [-]; the paper has none (1.0); benchmark 0.97"
    )


class PitchSystem(Frozen):
    """Hydraulic pitch actuator with the air-in-oil fault, paper (5)-(6)."""

    natural_frequency_fault_free: float = Field(11.11, gt=0, description="omega_n,0 [rad/s], paper II-F")
    damping_fault_free: float = Field(0.6, gt=0, description="zeta_0 [-], paper II-F")
    natural_frequency_high_air: float = Field(5.73, gt=0, description="omega_n,ha [rad/s], paper II-F")
    damping_high_air: float = Field(0.45, gt=0, description="zeta_ha [-], paper II-F")
    delay: float = Field(0.01, ge=0, le=1.0, description="t_d [s], paper II-F")
    rate_limit_deg_s: float = Field(10.0, gt=0, le=90, description="|beta_dot| limit [deg/s], paper II-F (typo fixed: +-10)")
    min_angle_deg: float = Field(-2.0, ge=-10, le=90, description="beta lower limit [deg], benchmark")
    max_angle_deg: float = Field(90.0, ge=-10, le=95, description="beta upper limit [deg], benchmark")
    air_content_fault_free_pct: float = Field(7.0, ge=0, le=100, description="air content at alpha = 0 [%], paper II-C")
    air_content_high_air_pct: float = Field(15.0, ge=0, le=100, description="air content at alpha = 1 [%], paper II-C")

    @model_validator(mode="after")
    def _check(self) -> PitchSystem:
        if self.max_angle_deg <= self.min_angle_deg:
            raise ValueError("max_angle_deg must exceed min_angle_deg")
        if self.air_content_high_air_pct <= self.air_content_fault_free_pct:
            raise ValueError("air_content_high_air_pct must exceed air_content_fault_free_pct")
        return self

    @property
    def rate_limit(self) -> float:
        """Pitch rate limit [rad/s]."""
        return math.radians(self.rate_limit_deg_s)

    @property
    def min_angle(self) -> float:
        """Lower pitch limit [rad]."""
        return math.radians(self.min_angle_deg)

    @property
    def max_angle(self) -> float:
        """Upper pitch limit [rad]."""
        return math.radians(self.max_angle_deg)

    def alpha_from_air_content(self, air_content_pct: float) -> float:
        """Fault level alpha [-] for an air content [%]; linear, design notes section 1 (docs/design-notes.md)."""
        lo, hi = self.air_content_fault_free_pct, self.air_content_high_air_pct
        return (air_content_pct - lo) / (hi - lo)

    def zeta(self, alpha: float) -> float:
        """Damping ratio zeta(alpha) [-], paper (6a)."""
        return (1.0 - alpha) * self.damping_fault_free + alpha * self.damping_high_air  # (6a)

    def omega_n(self, alpha: float) -> float:
        """Natural frequency omega_n(alpha) [rad/s], paper (6b)."""
        return (1.0 - alpha) * self.natural_frequency_fault_free + alpha * self.natural_frequency_high_air  # (6b)

    def alpha_from_omega_n(self, omega_n):
        """Fault level alpha [-] of a natural frequency omega_n [rad/s] (a float or an array): (6b) inverted."""
        wn0, wnha = self.natural_frequency_fault_free, self.natural_frequency_high_air
        return (wn0 - omega_n) / (wn0 - wnha)  # (6b) inverted


class Converter(Frozen):
    """Generator torque converter, paper (7)."""

    time_constant: float = Field(0.01, gt=0, description="tau_g [s], paper II-F")
    delay: float = Field(0.02, ge=0, le=1.0, description="t_g,d [s], paper II-F")
    rate_limit: float = Field(50e6, gt=0, description="|T_g_dot| limit [N m/s], paper II-F")
    max_torque: float = Field(60e3, gt=0, description="T_g upper limit [N m]; our choice (~1.9x rated)")


class Generator(Frozen):
    """Generator and rating, paper (8); ratings from the benchmark."""

    efficiency: float = Field(0.92, gt=0, le=1, description="eta_g [-], paper II-F")
    rated_speed: float = Field(162.0, gt=0, description="omega_g,nom [rad/s], benchmark")
    rated_power: float = Field(4.8e6, gt=0, description="P_g,nom [W], benchmark")

    @property
    def rated_torque(self) -> float:
        """Constant full-load torque T_g = P/(eta_g*omega_g) [N m], from (8)."""
        return self.rated_power / (self.efficiency * self.rated_speed)  # (8)


class Tower(Frozen):
    """First fore-aft tower mode and the geometry the wind model needs.

    The paper gives no tower data. Defaults are our choice for a 4.8 MW,
    87 m hub-height turbine, close to the NREL 5 MW reference tower.
    """

    enabled: bool = Field(True, description="simulate the fore-aft mode")
    first_mode_frequency_hz: float = Field(0.32, gt=0, le=5, description="f_t [Hz]; our choice (NREL 5MW: 0.32 Hz)")
    damping_ratio: float = Field(0.01, ge=0, lt=1, description="zeta_t structural [-]; our choice (1 %)")
    modal_mass: float = Field(4.4e5, gt=0, description="m_t [kg]; our choice (tower-top + modal tower mass)")
    hub_height: float = Field(87.0, gt=0, description="H [m], benchmark")
    radius: float = Field(2.2, gt=0, description="tower radius a [m], benchmark (tower shadow)")
    blade_distance: float = Field(4.7, gt=0, description="blade-tower distance k [m], benchmark")

    @property
    def omega(self) -> float:
        """Mode frequency [rad/s]."""
        return 2.0 * math.pi * self.first_mode_frequency_hz


class Measurement(Frozen):
    """Sensors: 100 Hz, white Gaussian noise, paper II-E."""

    sample_rate_hz: float = Field(100.0, gt=0, le=10000, description="f_s [Hz], paper II-E")
    torque_std: float = Field(90.0, ge=0, description="sigma_Tg [N m], paper II-E")
    pitch_std_deg: float = Field(0.2, ge=0, le=10, description="sigma_beta [deg], paper II-E")
    generator_speed_std: float = Field(0.016, ge=0, description="sigma_omega_g [rad/s], paper II-E")
    rotor_speed_std: float = Field(0.025, ge=0, description="sigma_omega_r [rad/s], paper II-E")
    enabled: bool = Field(True, description="add measurement noise")

    @property
    def sample_time(self) -> float:
        """Sample time [s]."""
        return 1.0 / self.sample_rate_hz


class TorqueControl(Frozen):
    """Generator-torque law over the whole operating region, shared by every pitch controller.

    Region 2 (partial load): T_g = K*omega_g^2, the benchmark's optimal-lambda
    law (Odgaard et al. 2009, mode 1), with the pitch at its lower limit.
    Region 2.5: linear in omega_g from K*omega_2^2 at omega_2 =
    ``transition_start_fraction``*omega_g,nom to the rated torque at omega_3 =
    ``transition_end_fraction``*omega_g,nom. Region 3 (full load, omega_g >=
    omega_3): the constant rated torque of the paper. The law is continuous in
    omega_g, so the hand-over needs no mode switch (no bump). See
    :mod:`wtftc.control.torque` and ``docs/simulator.md``.
    """

    partial_load: bool = Field(
        True, description="use the partial-load law below rated; false: constant rated torque at every speed (paper)"
    )
    optimal_gain: float | None = Field(
        None, gt=0, description="K [N m s^2/rad^2] of T_g = K*omega_g^2; null: from the Cp surface at beta_min"
    )
    transition_start_fraction: float = Field(
        0.80, gt=0, lt=1, description="omega_2/omega_g,nom [-]: end of region 2, start of region 2.5; our choice"
    )
    transition_end_fraction: float = Field(
        0.98, gt=0, lt=1, description="omega_3/omega_g,nom [-]: rated torque reached (region 3); our choice"
    )

    @model_validator(mode="after")
    def _check(self) -> TorqueControl:
        if self.transition_end_fraction <= self.transition_start_fraction:
            raise ValueError("transition_end_fraction must exceed transition_start_fraction")
        return self


class Turbine(Frozen):
    """The whole plant of paper Sec. II."""

    name: str = "sloth2010"
    aerodynamics: Aerodynamics = Aerodynamics()
    drive_train: DriveTrain = DriveTrain()
    pitch: PitchSystem = PitchSystem()
    converter: Converter = Converter()
    generator: Generator = Generator()
    tower: Tower = Tower()
    measurement: Measurement = Measurement()
    torque_control: TorqueControl = TorqueControl()


# --------------------------------------------------------------------------- wind


class MeanWind(Frozen):
    """Mean (hub-height) wind profile.

    kind = 'constant': ``speed``; 'piecewise_linear': ``times`` [s] and
    ``speeds`` [m/s], held flat outside; 'csv': ``file`` with columns
    time [s], speed [m/s].
    """

    kind: Literal["constant", "piecewise_linear", "csv"] = "constant"
    speed: float = Field(21.5, gt=0, lt=60, description="constant mean wind [m/s]")
    times: list[float] = Field(default_factory=list, description="breakpoints [s]")
    speeds: list[float] = Field(default_factory=list, description="wind at breakpoints [m/s]")
    file: str | None = Field(None, description="CSV path with columns time_s, speed_m_s")

    @model_validator(mode="after")
    def _check(self) -> MeanWind:
        if self.kind == "piecewise_linear":
            if len(self.times) < 2 or len(self.times) != len(self.speeds):
                raise ValueError("piecewise_linear needs times and speeds of equal length >= 2")
            if any(b <= a for a, b in zip(self.times, self.times[1:], strict=False)):
                raise ValueError("times must be strictly increasing")
            if any(s <= 0 for s in self.speeds):
                raise ValueError("speeds must be positive")
        if self.kind == "csv" and not self.file:
            raise ValueError("kind 'csv' needs file")
        return self


class Wind(Frozen):
    """Wind model: Kaimal turbulence, rotor admittance, shear, tower shadow (benchmark)."""

    mean: MeanWind = MeanWind()
    turbulence_intensity: float = Field(0.12, ge=0, le=0.5, description="TI [-], benchmark")
    length_scale: float = Field(600.0, gt=0, description="Kaimal length scale L [m], benchmark")
    shear_exponent: float = Field(0.1, ge=0, le=0.6, description="power-law exponent [-], benchmark")
    tower_shadow: bool = Field(True, description="Dolan & Lehn tower shadow on the lower half")
    shear: bool = Field(True, description="per-blade wind shear")
    rotor_admittance: bool = Field(True, description="rotor-admittance filter on turbulence")


# --------------------------------------------------------------------------- scenarios


class AirContent(Frozen):
    """Air content in the pitch oil over time, for one blade or all.

    kind = 'constant': ``value_pct``; 'step': ``before_pct`` until ``t_s``, then
    ``value_pct``; 'ramp': ``before_pct`` until ``t1_s``, linear to ``value_pct``
    at ``t2_s``. Either give percentages or, with ``alpha: true``-style keys,
    ``value_alpha`` / ``before_alpha`` in [0, 1] (fault level, paper (6)).
    """

    kind: Literal["constant", "step", "ramp"] = "constant"
    value_pct: float | None = Field(None, ge=0, le=100, description="air content [%]")
    before_pct: float | None = Field(None, ge=0, le=100, description="air content before the change [%]")
    value_alpha: float | None = Field(None, ge=0, le=1, description="fault level alpha [-]")
    before_alpha: float | None = Field(None, ge=0, le=1, description="fault level before the change [-]")
    t_s: float | None = Field(None, ge=0, description="step time [s]")
    t1_s: float | None = Field(None, ge=0, description="ramp start [s]")
    t2_s: float | None = Field(None, ge=0, description="ramp end [s]")

    @model_validator(mode="after")
    def _check(self) -> AirContent:
        if (self.value_pct is None) == (self.value_alpha is None):
            raise ValueError("give exactly one of value_pct or value_alpha")
        if self.kind in ("step", "ramp") and self.before_pct is None and self.before_alpha is None:
            raise ValueError(f"kind '{self.kind}' needs before_pct or before_alpha")
        if self.kind == "step" and self.t_s is None:
            raise ValueError("kind 'step' needs t_s")
        if self.kind == "ramp":
            if self.t1_s is None or self.t2_s is None:
                raise ValueError("kind 'ramp' needs t1_s and t2_s")
            if self.t2_s <= self.t1_s:
                raise ValueError("t2_s must exceed t1_s")
        return self

    def alpha(self, t: float, pitch: PitchSystem) -> float:
        """Fault level alpha(t) [-] at time t [s]; linear in air content (docs/design-notes.md, section 1)."""
        def _a(pct: float | None, a: float | None) -> float:
            return a if a is not None else pitch.alpha_from_air_content(pct)  # type: ignore[arg-type]

        end = _a(self.value_pct, self.value_alpha)
        if self.kind == "constant":
            return end
        start = _a(self.before_pct, self.before_alpha)
        if self.kind == "step":
            return end if t >= self.t_s else start  # type: ignore[operator]
        t1, t2 = self.t1_s, self.t2_s
        if t <= t1:  # type: ignore[operator]
            return start
        if t >= t2:  # type: ignore[operator]
            return end
        return start + (end - start) * (t - t1) / (t2 - t1)  # type: ignore[operator]



class DiagnosisError(Frozen):
    """An error of the fault diagnosis, applied to theta_f_hat inside the AFTC (docs/diagnosis.md).

    The AFTC schedules on theta_f = omega_n^2; this corrupts what it sees.
    kind = 'none': the estimate as is; 'bias': theta_f_hat*(1 + bias_fraction)
    + bias_rad2_s2 from ``t_s`` on (give one or both); 'delay': the estimate
    delayed by ``delay_s`` (the diagnosis reports no fault for the first
    ``delay_s``); 'stuck': from ``t_s`` on, frozen at the fault-free value
    (``stuck_at: fault_free``) or at the estimate at ``t_s`` (``stuck_at:
    last``); 'false_alarm': from ``t_s`` on, reports the omega_n^2 of
    ``reported_air_content_pct`` whatever the oil holds. The result is
    clipped to the synthesis range [omega_n,ha^2, omega_n,0^2]. PI and PFTC
    ignore it (they use no diagnosis). See ``wtftc.control.diagnosis_errors``.
    """

    kind: Literal["none", "bias", "delay", "stuck", "false_alarm"] = "none"
    t_s: float = Field(0.0, ge=0, description="start of the error [s] (bias, stuck, false_alarm)")
    bias_rad2_s2: float | None = Field(
        None, ge=-200, le=200, description="additive bias on theta_f_hat [rad^2/s^2] (bias)"
    )
    bias_fraction: float | None = Field(
        None, gt=-1, le=10, description="relative bias: theta_f_hat*(1 + bias_fraction) [-] (bias)"
    )
    delay_s: float | None = Field(None, gt=0, le=2000, description="detection delay [s] (delay)")
    stuck_at: Literal["fault_free", "last"] = Field(
        "fault_free", description="value the stuck estimate holds (stuck)"
    )
    reported_air_content_pct: float = Field(
        15.0, ge=0, le=100, description="air content the false alarm reports [%] (false_alarm), paper II-C: 15"
    )

    @model_validator(mode="after")
    def _check(self) -> DiagnosisError:
        used = {
            "none": set(),
            "bias": {"t_s", "bias_rad2_s2", "bias_fraction"},
            "delay": {"delay_s"},
            "stuck": {"t_s", "stuck_at"},
            "false_alarm": {"t_s", "reported_air_content_pct"},
        }[self.kind]
        extra = sorted(k for k in self.model_fields_set if k != "kind" and k not in used)
        if extra:
            raise ValueError(
                f"kind '{self.kind}' does not use {', '.join(extra)} "
                f"(it uses: {', '.join(sorted(used)) or 'nothing'})"
            )
        if self.kind == "bias" and self.bias_rad2_s2 is None and self.bias_fraction is None:
            raise ValueError("kind 'bias' needs bias_rad2_s2 [rad^2/s^2] or bias_fraction [-]")
        if self.kind == "delay" and self.delay_s is None:
            raise ValueError("kind 'delay' needs delay_s [s]")
        return self


class Scenario(Frozen):
    """One simulated situation: wind, fault timeline, duration and seed."""

    name: str = "nominal7"
    description: str = ""
    duration: float = Field(5000.0, gt=0, le=1e6, description="simulated time [s]")
    seed: int = Field(0, ge=0, description="root seed of numpy.random.SeedSequence")
    wind: Wind = Wind()
    air_content: AirContent = AirContent(value_pct=7.0)
    air_content_per_blade: Annotated[list[AirContent], Field(max_length=3)] | None = Field(
        None, description="three per-blade timelines; overrides air_content"
    )
    diagnosis_error: DiagnosisError | None = Field(
        None, description="error applied to the AFTC's fault estimate (docs/diagnosis.md); None: none"
    )

    @model_validator(mode="after")
    def _check(self) -> Scenario:
        if self.air_content_per_blade is not None and len(self.air_content_per_blade) != 3:
            raise ValueError("air_content_per_blade needs exactly 3 entries")
        return self

    def blade_air_content(self) -> tuple[AirContent, AirContent, AirContent]:
        """The three per-blade air-content timelines."""
        if self.air_content_per_blade is not None:
            a, b, c = self.air_content_per_blade
            return a, b, c
        return self.air_content, self.air_content, self.air_content
