"""tools/tustin_zoh_pairs.py: ZOH/Tustin changes paired by seed (issue 11's outcome over seeds)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pandas as pd
import pytest

_spec = importlib.util.spec_from_file_location(
    "tustin_zoh_pairs", Path(__file__).resolve().parent.parent / "tools" / "tustin_zoh_pairs.py")
tzp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tzp)


def _metrics(zoh_e2):
    rows = []
    for s, (t, z) in enumerate(zoh_e2):
        rows.append({"scenario": "fault15", "controller": "pftc", "seed_index": s, "status": "ok",
                     "ise_omega_g": t, "ise_beta_dot": 100.0})
        rows.append({"scenario": "fault15", "controller": "pftc_zoh", "seed_index": s, "status": "ok",
                     "ise_omega_g": z, "ise_beta_dot": 101.0})
    return pd.DataFrame(rows)


def test_pairs_by_seed_and_flags_a_seed_outside_3_percent():
    df = tzp.pairs(_metrics([(100.0, 102.0), (200.0, 180.0)]))
    e2 = df[df["metric"] == "int e^2"].iloc[0]
    assert e2["per_seed_pct"] == "+2.00 -10.00"
    assert e2["min_pct"] == pytest.approx(-10.0) and e2["max_pct"] == pytest.approx(2.0)
    assert not e2["within_3pct"]
    bd = df[df["metric"] == "int beta_dot^2"].iloc[0]
    assert bd["within_3pct"] and bd["mean_pct"] == pytest.approx(1.0)


def test_missing_results_is_exit_2(tmp_path, capsys):
    assert tzp.main([str(tmp_path)]) == 2
    assert "no metrics.csv" in capsys.readouterr().err


def test_plot_writes_a_png_with_the_tower_panel(tmp_path, capsys):
    m = _metrics([(100.0, 102.0), (200.0, 180.0)])
    m["std_tower_x"] = 0.03
    (tmp_path / "metrics.csv").write_text(m.to_csv(index=False))
    out = tmp_path / "pairs.png"
    assert tzp.main([str(tmp_path), "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5000
    assert f"wrote {out}" in capsys.readouterr().out
