"""NREL's ROSCO controller (compiled ``libdiscon.so``) in the loop (issue 18).

Controller type ``rosco``: at every control sample the kernel calls ROSCO's
DISCON through the Bladed ``avrSWAP`` interface (:mod:`wtftc.control.discon`)
with the measured signals of :mod:`wtftc.control.interface` - generator speed
(record 20) and rotor speed (21), the three blade pitch angles (4, 33, 34),
the generator torque (23), the shaft and electrical power (14, 15: omega_g*T_g
and eta_g*omega_g*T_g, paper (8)), the time step (3) and, if the DISCON.IN
asks for it (``WE_Mode = 0``: ROSCO filters the hub-height wind itself), the
wind (27) - and applies its demands through our actuators: the collective
pitch demand (record 45) to the three blades' pitch actuators (5)-(6) with
the air-in-oil fault, and the generator torque demand (47) to the converter
(7). With ``WE_Mode > 0`` (the shipped file: the extended Kalman filter)
ROSCO estimates the wind itself; record 27 then carries the wind only at
the first call, where ROSCO initialises its estimator from it, as OpenFAST
would. The wind we pass is the plant's rotor-effective wind (the only wind
the plant model has). ROSCO runs its own torque law (here ``VS_ControlMode``
of the file), so the turbine's shared torque law (issue 14) is not applied.

Each run opens its own :class:`wtftc.control.discon.DisconSession` (a
private copy of the library), so runs never share ROSCO's global state.

References
----------
.. [1] N. Abbas, D. Zalkind, L. Pao, A. Wright, "A reference open-source
   controller for fixed and floating offshore wind turbines", Wind Energy
   Science 7, 53-73, 2022 (ROSCO).
.. [2] ROSCO 2.10.6 source, ``rosco/toolbox/control_interface.py``.
"""

from __future__ import annotations

import contextlib
import functools
import math
from pathlib import Path

import numba as nb
import numpy as np

from wtftc import _jit  # noqa: F401
from wtftc.control.discon import (
    N_SWAP,
    SW_DT,
    SW_ELEC_POWER,
    SW_GEN_SPEED,
    SW_GEN_TORQUE,
    SW_HUB_WIND,
    SW_MECH_POWER,
    SW_PITCH1,
    SW_PITCH2,
    SW_PITCH3,
    SW_PITCH_DEM_COLL,
    SW_ROT_SPEED,
    SW_STATUS,
    SW_TIME,
    SW_TORQUE_DEM,
    DisconError,
    DisconSession,
    RoscoMissing,
    call_discon,
    find_rosco,
    int32_at,
    read_discon_in,
    swap_array,
)
from wtftc.control.interface import (
    KIND_ROSCO,
    U_T_G,
    Y_BETA1,
    Y_BETA2,
    Y_BETA3,
    Y_OMEGA_G,
    Y_OMEGA_R,
    Y_T_G,
    Y_TS,
    Y_V_TRUE,
    ControllerSpec,
)

__all__ = ["rosco_step", "build_rosco_controller", "resolve_paths", "rosco_session"]

# --- params layout (float64): addresses of the live session (filled by rosco_session), then settings
P_FN = 0  # address of DISCON
P_SWAP = 1  # address of avrSWAP (float32[N_SWAP])
P_FAIL = 2  # address of aviFAIL (int32)
P_INFILE = 3  # address of accINFILE (NUL-terminated)
P_OUTNAME = 4  # address of avcOUTNAME
P_MSG = 5  # address of avcMSG
P_WIND_EVERY = 6  # 1: pass the wind at every sample (DISCON.IN WE_Mode = 0); 0: first call only
P_ETA_G = 7  # generator efficiency eta_g [-] (record 15 = eta_g*omega_g*T_g, paper (8))
N_P = 8

# --- state layout (float64)
S_FAIL = 0  # aviFAIL of the last call (< 0: ROSCO failed; the run then stops)
S_T_FAIL = 1  # time of the failure [s] (-1: none)
S_CALLS = 2  # calls made by the kernel
N_S = 3


@nb.njit(cache=True, _nrt=True)  # its avrSWAP view (nb.carray) needs numba's reference counting
def rosco_step(t, y, state, params, u):
    """One control sample: measurements into avrSWAP, DISCON, demands out (layout in the module docstring).

    On aviFAIL < 0 the demands become NaN, so the kernel ends the run (status
    1) and :func:`rosco_session` raises ROSCO's message.
    """
    if state[S_FAIL] < 0.0:
        for i in range(4):
            u[i] = math.nan
        return
    sw = swap_array(params[P_SWAP], N_SWAP)
    sw[SW_STATUS] = 1.0
    sw[SW_TIME] = t
    sw[SW_DT] = y[Y_TS]
    sw[SW_PITCH1] = y[Y_BETA1]
    sw[SW_PITCH2] = y[Y_BETA2]
    sw[SW_PITCH3] = y[Y_BETA3]
    sw[SW_GEN_SPEED] = y[Y_OMEGA_G]
    sw[SW_ROT_SPEED] = y[Y_OMEGA_R]
    sw[SW_GEN_TORQUE] = y[Y_T_G]
    sw[SW_MECH_POWER] = y[Y_OMEGA_G] * y[Y_T_G]
    sw[SW_ELEC_POWER] = params[P_ETA_G] * y[Y_OMEGA_G] * y[Y_T_G]  # (8)
    if params[P_WIND_EVERY] > 0.5:
        sw[SW_HUB_WIND] = y[Y_V_TRUE]
    call_discon(params[P_FN], params[P_SWAP], params[P_FAIL], params[P_INFILE], params[P_OUTNAME], params[P_MSG])
    state[S_CALLS] += 1.0
    fail = int32_at(params[P_FAIL])
    if fail < 0:
        state[S_FAIL] = fail
        state[S_T_FAIL] = t
        for i in range(4):
            u[i] = math.nan
        return
    pitch = sw[SW_PITCH_DEM_COLL]  # collective demand, record 45
    u[0] = pitch
    u[1] = pitch
    u[2] = pitch
    u[U_T_G] = sw[SW_TORQUE_DEM]  # record 47


def resolve_paths(cfg) -> tuple[Path, Path, Path | None, str]:
    """(library, DISCON.IN, bundled-runtime folder, rosco version) for a ``rosco`` config.

    A ``null`` path is the installed wheel's; a missing wheel is
    :class:`~wtftc.control.discon.RoscoMissing` saying how to install it.
    """
    inst = None
    if cfg.library is None or cfg.discon_in is None:
        inst = find_rosco()
    library = Path(cfg.library).expanduser() if cfg.library is not None else inst.library
    discon = Path(cfg.discon_in).expanduser() if cfg.discon_in is not None else inst.example_dir / "DISCON.IN"
    if not library.is_file():
        how = "give controller.library the path of a compiled libdiscon.so, or " if cfg.library else ""
        raise RoscoMissing(f"controller '{cfg.name}': library: {library} not found ({how}"
                           f"{'install the wheel: ' if inst else 'or '}pip install --no-deps rosco==2.10.6)")
    if not discon.is_file():
        raise RoscoMissing(f"controller '{cfg.name}': discon_in: {discon} not found (give the path of a ROSCO "
                           "DISCON.IN, or null for the NREL-5MW file of the rosco wheel: "
                           "pip install --no-deps rosco==2.10.6)")
    libs = inst.libs_dir if inst is not None else None
    if libs is None:  # a user library inside a wheel layout: its bundled runtime, by its RPATH
        cand = library.parent.parent.parent / "rosco.libs"
        libs = cand if cand.is_dir() else None
    return library, discon, libs, (inst.version if inst else "")


@contextlib.contextmanager
def rosco_session(library: str, discon_in: str, logging_level: int | None, libs_dir: str | None,
                  params: np.ndarray, y0: np.ndarray, notes: list | None = None):
    """Open one ROSCO instance for one run; yields the kernel params with its addresses.

    ``y0``: the initial measurement vector (layout ``Y_*``) for the first call;
    ``notes``: gets ROSCO's warnings (what it wrote to stdout, its start-up
    banner left out).
    Raises :class:`~wtftc.control.discon.DisconError` with ROSCO's message if
    a call fails (the first one: a bad DISCON.IN).
    """
    dfile = read_discon_in(Path(discon_in))
    session = DisconSession(Path(library), dfile, logging_level=logging_level,
                            libs_dir=Path(libs_dir) if libs_dir else None)
    try:
        with session as s:
            yield from _run_session(s, dfile, library, params, y0)
    finally:
        if notes is not None:
            notes.extend(rosco_warnings(session.output_text))


def rosco_warnings(text: str) -> list[str]:
    """ROSCO's stdout without its start-up banner: one line per warning."""
    skip = ("Running ROSCO", "A wind turbine controller framework", "Developed in collaboration",
            "Delft University of Technology")
    out = []
    for line in text.splitlines():
        s = line.strip()
        if not s or set(s) <= set("-*") or any(k in s for k in skip):
            continue
        out.append(s)
    return out


def _run_session(s, dfile, library, params, y0):
    """The first call, then the live params for the kernel; after it, ROSCO's failure if any."""
    s.start(0.0, float(y0[Y_TS]), {
        SW_PITCH1: y0[Y_BETA1], SW_PITCH2: y0[Y_BETA2], SW_PITCH3: y0[Y_BETA3],
        SW_GEN_SPEED: y0[Y_OMEGA_G], SW_ROT_SPEED: y0[Y_OMEGA_R], SW_GEN_TORQUE: y0[Y_T_G],
        SW_MECH_POWER: y0[Y_OMEGA_G] * y0[Y_T_G],
        SW_ELEC_POWER: params[P_ETA_G] * y0[Y_OMEGA_G] * y0[Y_T_G],
        SW_HUB_WIND: y0[Y_V_TRUE],
    })
    live = np.array(params, dtype=np.float64, copy=True)
    live[P_FN:P_MSG + 1] = s.addresses
    yield live
    if s.fail[0] < 0:  # the kernel stopped on a failed call: raise ROSCO's message
        raise DisconError(f"{Path(library).name} (DISCON.IN {dfile.path}) failed at t = "
                          f"{float(s.swap[SW_TIME]):g} s: {s.message() or '(no message)'}")




#: (DISCON.IN record, what it must equal on the turbine, unit): a file tuned for another turbine
#: regulates to another rated point, so it is refused rather than run as something else.
_RATED_RECORDS = (
    ("PC_RefSpd", lambda t: t.generator.rated_speed, "rad/s", "generator.rated_speed"),
    ("VS_RtPwr", lambda t: t.generator.rated_power, "W", "generator.rated_power"),
    ("WE_GearboxRatio", lambda t: t.drive_train.gear_ratio, "-", "drive_train.gear_ratio"),
)
#: Relative mismatch that makes a DISCON.IN another turbine's [-]: the file prints these to >= 5 digits.
RATED_TOLERANCE = 0.01


def _check_turbine(cfg, dfile, turbine) -> None:
    from wtftc.errors import UsageError

    bad = []
    for key, want, unit, ours in _RATED_RECORDS:
        if key not in dfile.values:
            continue
        got = float(dfile.floats(key)[0])
        w = float(want(turbine))
        if abs(got / w - 1.0) > RATED_TOLERANCE:
            bad.append(f"{key} = {got:g} {unit} vs turbine '{turbine.name}' {ours} = {w:g} {unit}")
    if bad:
        raise UsageError(
            f"controller '{cfg.name}': DISCON.IN {dfile.path} is tuned for another turbine ({'; '.join(bad)}; "
            f"expected within {RATED_TOLERANCE:.0%}); give controller.discon_in a file tuned for this turbine "
            "(the shipped one is the NREL 5 MW's: use turbine nrel5mw)")


def build_rosco_controller(cfg, turbine, scenario) -> ControllerSpec:
    """Kernel spec for a ``rosco`` controller config on ``turbine``.

    Checks the wheel, the library and the DISCON.IN now (clear errors, exit
    2; a file whose rated speed, power or gear ratio is not the turbine's is
    refused), then leaves the loading to :func:`rosco_session`, once per run.
    """
    library, discon, libs, version = resolve_paths(cfg)
    dfile = read_discon_in(discon)
    try:
        we_mode = int(float(dfile.get("WE_Mode")))
    except ValueError:
        from wtftc.errors import UsageError

        raise UsageError(f"DISCON.IN {discon}: WE_Mode: not an integer (got {dfile.get('WE_Mode')!r})") from None
    _check_turbine(cfg, dfile, turbine)
    params = np.zeros(N_P)
    params[P_WIND_EVERY] = 1.0 if we_mode == 0 else 0.0
    params[P_ETA_G] = turbine.generator.efficiency
    state0 = np.zeros(N_S)
    state0[S_T_FAIL] = -1.0
    info = {
        "type": "rosco",
        "library": str(library),
        "discon_in": str(dfile.path),
        "perf_file": str(dfile.perf_file().resolve()),
        "rosco_version": version,
        "we_mode": we_mode,
        "rated_speed_discon_rad_s": float(dfile.floats("PC_RefSpd")[0]) if "PC_RefSpd" in dfile.values else None,
    }
    session = functools.partial(rosco_session, str(library), str(dfile.path), cfg.logging_level,
                                str(libs) if libs else None)
    return ControllerSpec(name=cfg.name, kind=KIND_ROSCO, params=params, state0=state0, info=info, session=session)
