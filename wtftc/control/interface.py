"""The controller interface of the simulation kernel.

The whole time loop runs in one ``numba.njit(cache=True)`` function. A numba
kernel that takes a jitted function as an argument is recompiled in every
fresh process (measured: ~1 s each time, never cached), so controllers plug
in by an integer ``kind`` and flat float arrays instead:

- ``kind``: which compiled step function the kernel calls (``KIND_*`` below);
- ``params``: a float64 vector, packed and unpacked by the controller's own
  module (matrices flattened in C order);
- ``state0``: the initial float64 controller state, mutated in place.

At every sample (100 Hz) the kernel fills the measurement vector ``y``
(layout ``Y_*``) and calls ``step(t, y, state, params, u)``, which writes
``u`` (layout ``U_*``): the three pitch references [rad] and the generator
torque reference [N m].

To add a controller: write an ``@njit(cache=True)`` step function with that
signature in its own module, give it a new ``KIND_*`` code here, add one
branch to ``wtftc.sim.kernel._controller_step``, and return a
:class:`ControllerSpec` from Python.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

# --- controller kinds
KIND_CONSTANT = 0  # holds u = params[0:4] (open loop; tests)
KIND_PI = 1  # wtftc.control.pi.pi_step
KIND_LPV = 2  # wtftc.control.lpv_runtime.lpv_step
KIND_ROSCO = 3  # wtftc.control.rosco.rosco_step (ROSCO's libdiscon.so, issue 18)

# --- measurement vector y (what the controller sees at each sample)
Y_OMEGA_R = 0  # measured rotor speed [rad/s]
Y_OMEGA_G = 1  # measured generator speed [rad/s]
Y_T_G = 2  # measured generator torque [N m]
Y_BETA1 = 3  # measured pitch angle, blade 1 [rad]
Y_BETA2 = 4  # blade 2 [rad]
Y_BETA3 = 5  # blade 3 [rad]
Y_V_TRUE = 6  # true rotor-effective wind speed [m/s] (oracle only)
Y_THETA_F_TRUE = 7  # true mean omega_n^2 over the blades [rad^2/s^2] (oracle only)
Y_TS = 8  # sample time [s]
N_Y = 9

# --- input vector u (what the controller returns)
U_BETA1 = 0  # pitch reference, blade 1 [rad]
U_BETA2 = 1
U_BETA3 = 2
U_T_G = 3  # generator torque reference [N m]
N_U = 4


@dataclass(frozen=True)
class ControllerSpec:
    """A controller ready for the kernel.

    Parameters
    ----------
    name : str
        Label for results (``reference``, ``aftc``, ...).
    kind : int
        One of the ``KIND_*`` codes.
    params : numpy.ndarray
        Flat float64 parameter vector, layout owned by the controller module.
    state0 : numpy.ndarray
        Initial float64 state vector (copied before each run).
    info : dict
        Free-form metadata recorded with the results.
    torque_params : numpy.ndarray
        The generator-torque law shared by every pitch controller
        (:func:`wtftc.control.torque.torque_params`, partial load and the
        transition, issue 14); empty: the controller's own torque reference.
    session : callable or None
        For a controller with resources per run (ROSCO's library, issue 18):
        ``session(params, y0, notes)`` returns a context manager that opens
        them for one run and yields the live ``params``; ``y0`` is the
        initial measurement vector, ``notes`` a list that gets the library's
        messages (``SimResult.info["controller_messages"]``). None:
        ``params`` as they are.
    """

    name: str
    kind: int
    params: np.ndarray
    state0: np.ndarray
    info: dict = field(default_factory=dict)
    torque_params: np.ndarray = field(default_factory=lambda: np.zeros(0))
    session: Callable | None = None
