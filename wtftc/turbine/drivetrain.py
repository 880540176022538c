"""Two-mass drive train, paper (2)-(4): the linear matrices and the steady state.

State [omega_r, omega_g, theta_Delta] (rotor and generator speed [rad/s],
shaft twist [rad]), inputs [T_a, T_g] [N m]::

    J_r omega_r'     = T_a - K_dt theta_Delta - (B_dt + B_r) omega_r + B_dt/N_g omega_g           (2)
    J_g omega_g'     = eta_dt K_dt/N_g theta_Delta + eta_dt B_dt/N_g omega_r
                       - (eta_dt B_dt/N_g^2 + B_g) omega_g - T_g                                   (3)
    theta_Delta'     = omega_r - omega_g/N_g                                                       (4)

eta_dt multiplies the shaft torque on the generator side, as in the benchmark
(paper: eta_dt = 1). Used by the simulation kernel (:mod:`wtftc.sim.kernel`,
exact ZOH/FOH steps), the LPV model (:func:`wtftc.lpv.model.physical_matrices`,
with the linearised aerodynamic damping dT_a/domega_r) and the wind estimator
(:func:`wtftc.control.wind_estimator.drive_train_observer_model`).

References
----------
C. Sloth, T. Esbensen and J. Stoustrup, "Active and passive fault-tolerant
LPV control of wind turbines", ACC 2010, Sec. II-B.
"""

from __future__ import annotations

import numpy as np

from wtftc.params import DriveTrain

__all__ = ["drive_train_matrices", "steady_twist"]


def drive_train_matrices(d: DriveTrain, aero_damping: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A, B) of (2)-(4); state [omega_r, omega_g, theta_Delta], input [T_a, T_g].

    Parameters
    ----------
    d : wtftc.params.DriveTrain
    aero_damping : float
        dT_a/domega_r [N m s/rad] of a linearised aerodynamic torque, added to
        (2) (0: T_a is an input).

    Returns
    -------
    A : (3, 3) ndarray [1/s, and N m/(kg m^2) for the twist column]
    B : (3, 2) ndarray [1/(kg m^2)]
    """
    jr, jg, k, b = d.rotor_inertia, d.generator_inertia, d.torsion_stiffness, d.torsion_damping
    br, bg, ng, eta = d.rotor_friction, d.generator_friction, d.gear_ratio, d.efficiency
    a = np.array(
        [
            [(aero_damping - (b + br)) / jr, b / (ng * jr), -k / jr],  # (2)
            [eta * b / (ng * jg), -(eta * b / ng**2 + bg) / jg, eta * k / (ng * jg)],  # (3)
            [1.0, -1.0 / ng, 0.0],  # (4)
        ]
    )
    bm = np.array([[1.0 / jr, 0.0], [0.0, -1.0 / jg], [0.0, 0.0]])  # (2): T_a/J_r, (3): -T_g/J_g
    return a, bm


def steady_twist(d: DriveTrain, omega_g: float, T_g: float) -> float:
    """Steady shaft twist theta_Delta [rad] at generator speed omega_g [rad/s] and torque T_g [N m].

    (3) with omega_g' = 0 and omega_r = omega_g/N_g:
    K_dt theta_Delta = N_g (B_g omega_g + T_g)/eta_dt.
    """
    return d.gear_ratio * (d.generator_friction * omega_g + T_g) / (d.efficiency * d.torsion_stiffness)  # (3)
