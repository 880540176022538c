"""Shared helpers for the simulator tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wtftc.config import load_controller
from wtftc.control.interface import KIND_CONSTANT, ControllerSpec
from wtftc.control.pi import reference_pi
from wtftc.params import Measurement, Scenario, Tower, Turbine, Wind
from wtftc.turbine.aero import load_surface
from wtftc.turbine.operating_point import operating_point

TURBINE = Turbine()
SURF = load_surface(TURBINE.aerodynamics)
QUIET = Turbine(measurement=Measurement(enabled=False), tower=Tower(enabled=False))
CALM = Wind(turbulence_intensity=0.0, shear=False, tower_shadow=False)


def benchmark_pi(turbine: Turbine, beta0_deg: float, **gains) -> ControllerSpec:
    """The PI with the benchmark gains (``configs/controllers/benchmark_pi.yaml``; ``gains`` override
    kp, ki) and the turbine's speed reference, pitch limits and rated torque."""
    cfg = load_controller("benchmark_pi")
    p = turbine.pitch
    return reference_pi(kp=gains.get("kp", cfg.kp), ki=gains.get("ki", cfg.ki),
                        rated_generator_speed=turbine.generator.rated_speed, beta_min_deg=p.min_angle_deg,
                        beta_max_deg=p.max_angle_deg, generator_torque=turbine.generator.rated_torque,
                        beta0_deg=beta0_deg)


def pi_for(turbine: Turbine, v: float) -> ControllerSpec:
    op = operating_point(v, turbine, SURF)
    return benchmark_pi(turbine, float(np.degrees(op.beta)))


def constant(beta: float | tuple[float, float, float], torque: float) -> ControllerSpec:
    b = (beta, beta, beta) if np.isscalar(beta) else beta
    return ControllerSpec("constant", KIND_CONSTANT, np.array([*b, torque], float), np.zeros(0))


def calm(v: float, duration: float, **kw) -> Scenario:
    wind = Wind(mean={"kind": "constant", "speed": v}, turbulence_intensity=0.0, shear=False, tower_shadow=False, **kw)
    return Scenario(duration=duration, wind=wind)


#: The results root of the test runs: the checkout, whose ``results/controllers/`` holds the
#: synthesised controllers (``make synthesize``; a test that needs one builds it there).
RESULTS_ROOT = Path(__file__).resolve().parent.parent
