"""`wtftc simulate` end to end (issue 4): files, columns, units, resume, errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import h5py
import pandas as pd

REQUIRED = ["case_id", "scenario", "controller", "seed", "status", "ise_omega_g", "ise_beta_dot",
            "rms_speed_error", "max_overspeed", "mean_power", "pitch_travel", "wall_time",
            "config_hash", "package_version"]


def _wtftc(*args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("WTFTC_CONFIG_DIR", None)
    return subprocess.run([sys.executable, "-m", "wtftc.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_simulate_nominal7_reference_60s_writes_the_files(tmp_path):
    r = _wtftc("simulate", "--scenario", "nominal7", "--controller", "reference", "--duration", "60", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "results" / "simulate"
    df = pd.read_csv(out / "metrics.csv")
    assert set(REQUIRED) <= set(df.columns)
    assert len(df) == 1
    row = df.iloc[0]
    assert row.status == "ok" and row.scenario == "nominal7" and row.controller == "reference"
    assert row.ise_omega_g > 0 and row.ise_beta_dot > 0
    assert row.pitch_rate_source == "true_pitch"
    assert abs(row.mean_power - 4.8e6) < 0.05 * 4.8e6
    assert "nominal7-60s__reference__s000" in r.stdout and "int e^2" in r.stdout  # the printed table
    h5 = out / "cases" / f"{row.case_id}.h5"
    with h5py.File(h5, "r") as f:
        assert f["omega_g"].attrs["units"] == "rad/s"
        assert f["beta"].attrs["units"] == "rad" and f["beta"].shape[1] == 3
        assert f["t"][-1] > 59.0
        assert f.attrs["ise_omega_g"] == row.ise_omega_g
        assert json.loads(f.attrs["metric_units"])["ise_beta_dot"] == "deg^2/s"
    rec = json.loads((out / "cases" / f"{row.case_id}.done.json").read_text())
    assert rec["config_hash"] == row.config_hash and len(rec["h5_sha256"]) == 64
    assert (out / "resolved_config.yaml").exists()
    # a second run finds the case finished
    r2 = _wtftc("simulate", "--scenario", "nominal7", "--controller", "reference", "--duration", "60", cwd=tmp_path)
    assert r2.returncode == 0 and "1 of 1 cases already finished" in r2.stderr


def test_simulate_unknown_names_are_config_errors(tmp_path):
    r = _wtftc("simulate", "--scenario", "nominal8", "--controller", "refrence", "--duration", "1", cwd=tmp_path)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert "nominal8" in r.stderr and "did you mean 'nominal7'" in r.stderr
    assert "refrence" in r.stderr and "reference" in r.stderr


def test_table_and_plots_rebuild_from_stored_results(tmp_path):
    r = _wtftc("simulate", "--scenario", "nominal7,fault15", "--controller", "reference", "--duration", "20",
               "--seeds", "2", "-j", "1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "results" / "simulate"
    t = _wtftc("table", "--study", str(out), cwd=tmp_path)
    assert t.returncode == 0, t.stderr
    assert "normalised to 'reference'" in t.stdout
    tab = pd.read_csv(out / "table1.csv")
    for c in ["air_content_pct", "controller", "speed_error_norm", "pitch_rate_norm",
              "paper_speed_error_norm", "paper_pitch_rate_norm"]:
        assert c in tab.columns
    base = tab[(tab.air_content_pct == 7) & (tab.controller == "reference")].iloc[0]
    assert base.speed_error_norm == 1.0 and base.pitch_rate_norm == 1.0
    hi = tab[tab.air_content_pct == 15].iloc[0]
    # paper re-normalised to the PI at 7 %: 1.79/1.59 and 10.71/1.17
    assert abs(hi.paper_speed_error_norm - 1.79 / 1.59) < 1e-3
    assert abs(hi.paper_pitch_rate_norm - 10.71 / 1.17) < 1e-3
    p = _wtftc("plot", "fig5", "--study", str(out), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert (out / "fig5.png").stat().st_size > 10000 and (out / "fig5.pdf").exists()
    p = _wtftc("plot", "sweep", "--study", str(out), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert (out / "air_content_sweep.png").exists()
