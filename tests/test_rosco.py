"""The NREL 5 MW preset and ROSCO's compiled controller in the loop (issue 18).

Oracles: ROSCO's own NREL 5 MW files (its Cp table, its DISCON.IN's pitch
schedule PC_GS_angles computed by the ROSCO toolbox from that table), the
rated values of Jonkman et al. (2009) that ROSCO regulates to, and ROSCO's
own "already loaded" check for its global state.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _simhelp import RESULTS_ROOT

from wtftc.config import load_controller, load_scenario, load_turbine
from wtftc.params import MeanWind, Scenario, Wind
from wtftc.turbine.aero import cp, ct, load_surface, read_cp_ct_cq, resolve_cp_model
from wtftc.turbine.operating_point import operating_point

try:
    from wtftc.control.discon import find_rosco

    ROSCO = find_rosco()
    HAVE_ROSCO = ROSCO.library.is_file()
except Exception:  # noqa: BLE001 - the wheel is optional
    HAVE_ROSCO = False

needs_rosco = pytest.mark.skipif(not HAVE_ROSCO, reason="rosco wheel not installed (pip install --no-deps rosco==2.10.6)")
TURBINE = load_turbine("nrel5mw")


def test_nrel5mw_rated_values_match_jonkman_2009():
    g, d = TURBINE.generator, TURBINE.drive_train
    assert abs(g.rated_torque - 43093.55) < 0.5  # J09 Table 5-1: rated generator torque 43,093.55 N m
    assert abs(g.rated_speed * 30 / np.pi - 1173.7) < 0.01  # J09: rated generator speed 1173.7 rpm
    assert abs(g.rated_speed / d.gear_ratio * 30 / np.pi - 12.1) < 0.005  # J09 Table 1-1: rated rotor speed 12.1 rpm
    assert abs(TURBINE.aerodynamics.radius - 63.0) < 1e-4  # J09 Table 1-1: rotor diameter 126 m
    # J09 Sec. 7.3: drivetrain inertia cast to the LSS 43,702,538 kg m^2 (DISCON.IN WE_Jtot)
    assert abs(d.rotor_inertia + d.gear_ratio**2 * d.generator_inertia - 43702538.057) < 1.0


def test_roscos_cp_table_loads_through_the_existing_loader():
    """The real ROSCO file: its title line says 'wind turbine' and was once taken for the wind-speed section."""
    path = resolve_cp_model(TURBINE.aerodynamics.cp_model)
    pitch, tsr, cpm, ctm, _ = read_cp_ct_cq(path)
    assert cpm.shape == (26, 36) and pitch[0] == -5.0 and pitch[-1] == 30.0 and tsr[-1] == 14.5
    s = load_surface(TURBINE.aerodynamics)
    T, P = np.meshgrid(tsr, np.radians(pitch), indexing="ij")
    # an interpolating spline (penalty 1e-9) reproduces the nodes to the table's printed digits (1e-6)
    assert np.abs(cp(T, P, s) - cpm).max() < 1e-6
    assert np.abs(ct(T, P, s) - ctm).max() < 1e-6


@needs_rosco
def test_packaged_cp_file_is_the_wheels_byte_for_byte():
    shipped = Path(resolve_cp_model("package:Cp_Ct_Cq.NREL5MW.txt")).read_bytes()
    assert shipped == (ROSCO.example_dir / "Cp_Ct_Cq.NREL5MW.txt").read_bytes()


def _pc_gs_difference_deg(turbine) -> tuple[np.ndarray, np.ndarray]:
    from wtftc.control.discon import read_discon_in

    d = read_discon_in(ROSCO.example_dir / "DISCON.IN")
    n = int(d.floats("PC_GS_n")[0])
    winds = d.floats("PS_WindSpeeds")[-n:]  # the toolbox's above-rated points (v_rated, v_max] of its 60-point grid
    ours = np.array([operating_point(v, turbine, load_surface(turbine.aerodynamics)).beta for v in winds])
    return winds, np.degrees(ours - d.floats("PC_GS_angles"))


@needs_rosco
def test_steady_pitch_trajectory_reproduces_roscos_pc_gs_angles():
    """PC_GS_angles: ROSCO's steady pitch, 30 winds 11.85..25 m/s, printed to 1e-3 rad (0.029 deg).

    ROSCO holds the rotor power at its value at v_rated = 11.4 m/s (5.23 MW from
    the same table, 1.2 % under J09's rated 5.297 MW that our trajectory holds)
    and interpolates the table linearly in pitch: that moves the angle by at
    most 0.23 deg (at 11.85 m/s, where dCp/dbeta is smallest); 0.25 deg bounds it.
    """
    winds, diff = _pc_gs_difference_deg(TURBINE)
    assert winds[0] > 11.4 and winds[-1] == 25.0 and len(winds) == 30
    assert np.abs(diff).max() < 0.25, diff
    assert np.abs(diff[winds > 15.0]).max() < 0.1  # away from rated the power definitions matter less
    # the check can fail: 5 % more rated power is another trajectory
    other = TURBINE.model_copy(update={"generator": TURBINE.generator.model_copy(update={"rated_power": 5.25e6})})
    assert np.abs(_pc_gs_difference_deg(other)[1]).max() > 0.25


def _steady(v: float, duration: float = 200.0) -> Scenario:
    return Scenario(name=f"steady{v:g}", duration=duration,
                    wind=Wind(mean=MeanWind(kind="constant", speed=v), turbulence_intensity=0.0))


@needs_rosco
def test_rosco_regulates_rated_speed_and_power_in_steady_wind(capfd):
    """Issue 18: with ROSCO on our plant, mean omega_g within 1 % and mean P within 2 % of rated at 14, 18, 24 m/s."""
    from wtftc.sim.factory import build_controller
    from wtftc.sim.kernel import simulate

    ctrl = load_controller("rosco")
    g = TURBINE.generator
    for v in (14.0, 18.0, 24.0):
        sc = _steady(v)
        r = simulate(TURBINE, sc, build_controller(ctrl, TURBINE, sc, root=RESULTS_ROOT))
        assert r.status == "ok", r.reason
        k = r.t >= 100.0  # after the start-up transient
        assert abs(r.omega_g[k].mean() / g.rated_speed - 1.0) < 0.01
        assert abs(r.P_g[k].mean() / g.rated_power - 1.0) < 0.02
        # the pitch it settles at is our steady trajectory's (shear and tower shadow make it oscillate)
        assert abs(np.degrees(r.beta[k, 0].mean() - operating_point(v, TURBINE, load_surface(TURBINE.aerodynamics)).beta)) < 0.5
    out = capfd.readouterr().out
    assert "ROSCO" not in out and "Running" not in out  # the library never prints: its banner went to the log


@needs_rosco
def test_rosco_runs_are_independent_of_global_state():
    """ROSCO refuses a second first call in one loaded library; each run loads its own copy."""
    from wtftc.control.discon import DisconError, DisconSession, read_discon_in
    from wtftc.sim.factory import build_controller
    from wtftc.sim.kernel import simulate

    sc = load_scenario("nrel5mw_nominal7")
    spec = build_controller(load_controller("rosco"), TURBINE, sc, root=RESULTS_ROOT)
    a = simulate(TURBINE, sc, spec, duration=20.0)
    b = simulate(TURBINE, sc, spec, duration=20.0)
    assert a.status == b.status == "ok"
    np.testing.assert_array_equal(a.omega_g, b.omega_g)  # bit-identical: no state carried over
    np.testing.assert_array_equal(a.beta_ref, b.beta_ref)
    # two threads of one process (a threaded Dask worker): serialised, still identical
    import threading

    out = []
    threads = [threading.Thread(target=lambda: out.append(simulate(TURBINE, sc, spec, duration=20.0)))
               for _ in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert len(out) == 2 and all(np.array_equal(r.omega_g, a.omega_g) for r in out)
    # ROSCO's own guard, which the private copies avoid
    with DisconSession(ROSCO.library, read_discon_in(ROSCO.example_dir / "DISCON.IN"),
                       libs_dir=ROSCO.libs_dir) as s:
        s.start(0.0, 0.01, {})
        with pytest.raises(DisconError, match="already been loaded"):
            s.call(0)


def _wtftc(*args, cwd, env_extra=None):
    env = dict(os.environ, MPLBACKEND="Agg", **(env_extra or {}))
    env.pop("WTFTC_CONFIG_DIR", None)
    return subprocess.run([sys.executable, "-m", "wtftc.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@needs_rosco
def test_rosco_60s_turbulent_case_in_the_worker_pool(tmp_path):
    """The CI case of issue 18: 60 s of nrel5mw_nominal7 under ROSCO, two seeds on two worker processes."""
    import pandas as pd

    r = _wtftc("simulate", "--study", "nrel5mw_table1", "--controller", "rosco", "--scenario", "nrel5mw_nominal7",
               "--duration", "60", "--seeds", "2", "-j", "2", "--out", "out", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(tmp_path / "out" / "metrics.csv", comment="#")
    assert list(df.status) == ["ok", "ok"]
    assert (abs(df.mean_power / 5e6 - 1.0) < 0.02).all()
    assert "Running ROSCO" not in r.stdout + r.stderr


def test_missing_rosco_library_is_exit_2_with_the_install_command(tmp_path):
    cfg = tmp_path / "myrosco.yaml"
    cfg.write_text(f"name: myrosco\ntype: rosco\nlibrary: {tmp_path / 'nope' / 'libdiscon.so'}\n"
                   f"discon_in: {tmp_path / 'DISCON.IN'}\n")
    r = _wtftc("simulate", "--study", "nrel5mw_table1", "--controller", str(cfg), "--scenario", "nrel5mw_nominal7",
               "--duration", "1", "--out", "out", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    assert "libdiscon.so not found" in r.stderr and "pip install --no-deps rosco==2.10.6" in r.stderr


def test_absent_wheel_names_the_install_command(monkeypatch):
    from importlib import metadata

    from wtftc.control import discon

    def none(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "distribution", none)
    with pytest.raises(discon.RoscoMissing, match=r"pip install --no-deps rosco==2\.10\.6") as e:
        discon.find_rosco()
    assert e.value.exit_code == 2


@needs_rosco
def test_a_discon_in_that_rosco_rejects_raises_its_message(tmp_path):
    """aviFAIL < 0 at the first call: ROSCO's own message, no run; a relative PerfFileName is resolved."""
    from wtftc.config import RoscoControllerConfig
    from wtftc.control.discon import DisconError
    from wtftc.sim.factory import build_controller
    from wtftc.sim.kernel import simulate

    src = (ROSCO.example_dir / "DISCON.IN").read_text()
    bad = src.replace("2                   ! VS_ControlMode", "9                   ! VS_ControlMode")
    assert bad != src
    (tmp_path / "DISCON.IN").write_text(bad)
    (tmp_path / "Cp_Ct_Cq.NREL5MW.txt").write_bytes((ROSCO.example_dir / "Cp_Ct_Cq.NREL5MW.txt").read_bytes())
    cfg = RoscoControllerConfig(name="bad", discon_in=str(tmp_path / "DISCON.IN"))
    sc = _steady(18.0, duration=1.0)
    spec = build_controller(cfg, TURBINE, sc, root=RESULTS_ROOT)
    assert spec.info["perf_file"] == str(tmp_path / "Cp_Ct_Cq.NREL5MW.txt")
    with pytest.raises(DisconError, match="VS_ControlMode"):
        simulate(TURBINE, sc, spec)
    # the same folder with the valid file runs
    (tmp_path / "DISCON.IN").write_text(src)
    assert simulate(TURBINE, sc, build_controller(cfg, TURBINE, sc, root=RESULTS_ROOT)).status == "ok"


@needs_rosco
def test_roscos_nrel5mw_file_on_another_turbine_is_refused(tmp_path):
    """Run as asked or not at all: on the benchmark turbine the NREL 5 MW file regulates to 122.9, not 162 rad/s
    (measured: -24 % mean speed at 18 m/s), so it is exit 2 naming the records."""
    r = _wtftc("simulate", "--scenario", "nominal7", "--controller", "rosco", "--duration", "1", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    assert "PC_RefSpd = 122.91 rad/s vs turbine 'sloth2010' generator.rated_speed = 162 rad/s" in r.stderr
    assert "VS_RtPwr" in r.stderr and "WE_GearboxRatio" in r.stderr


def test_synthesize_turbine_option_names_unknown_turbines(tmp_path):
    r = _wtftc("synthesize", "--controller", "aftc", "--turbine", "nrel5nw", cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "nrel5nw" in r.stderr and "nrel5mw" in r.stderr  # the close match
