"""The diagnosis-error table (issue 7): layout, normalisation, the AFTC/PFTC verdict, the CLI."""

from __future__ import annotations

import math

import pandas as pd
import pytest
from typer.testing import CliRunner

from wtftc.config import load_study
from wtftc.diagnosis_report import build_diagnosis_table, describe_error, diagnosis_labels


def _df() -> pd.DataFrame:
    rows = []
    vals = {  # (scenario, controller): (ise_omega_g, ise_beta_dot)
        ("nominal7", "aftc"): (200.0, 5000.0), ("nominal7", "pftc"): (300.0, 4000.0),
        ("nominal7", "reference"): (220.0, 27000.0),
        ("diag_bias", "aftc"): (500.0, 6000.0), ("diag_bias", "pftc"): (250.0, 4500.0),
        ("diag_bias", "reference"): (2e5, 3e5),
    }
    for (s, c), (e, b) in vals.items():
        rows.append({"case_id": f"{s}__{c}__s000", "scenario": s, "controller": c, "status": "ok", "reason": "",
                     "ise_omega_g": e, "ise_beta_dot": b})
    rows.append({"case_id": "diag_bias__aftc__s001", "scenario": "diag_bias", "controller": "aftc",
                 "status": "diverged", "reason": "overspeed", "ise_omega_g": 1e9, "ise_beta_dot": 1e9})
    return pd.DataFrame(rows)


def test_normalised_to_the_aftc_at_nominal7_and_verdict():
    tab = build_diagnosis_table(_df(), {"nominal7": "7 %", "diag_bias": "15 %; bias"})
    f = tab.frame.set_index("scenario")
    assert f.loc["nominal7", "aftc__ise_omega_g_norm"] == 1.0
    assert f.loc["nominal7", "pftc__ise_beta_dot_norm"] == pytest.approx(0.8)
    assert f.loc["diag_bias", "aftc__ise_omega_g_norm"] == pytest.approx(2.5)  # the diverged seed is left out
    assert f.loc["diag_bias", "better"] == "pftc (2.00 x)"
    assert f.loc["nominal7", "better"] == "aftc (1.50 x)"
    assert any("diverged" in n for n in tab.notes)
    md = tab.markdown()
    assert "| diag_bias | 15 %; bias | 2.5 / 1.2 | 1.25 / 0.9 | 1000 / 60 | pftc (2.00 x) |" in md


def test_missing_normaliser_is_a_clear_error():
    df = _df()
    with pytest.raises(ValueError, match="normalising case aftc at fault15"):
        build_diagnosis_table(df, normalize=("aftc", "fault15"))
    tab = build_diagnosis_table(df[df.controller != "pftc"])
    assert tab.frame.better.eq("-").all() and math.isnan(tab.frame.get("pftc__ise_omega_g", pd.Series([math.nan]))[0])


def test_labels_of_the_shipped_study():
    labels = diagnosis_labels("diagnosis")
    assert labels["diag_bias"] == "15 %; bias +50 %"
    assert labels["diag_delay"] == "7 -> 15 % step at 1000 s; 600 s late"
    assert labels["diag_stuck"] == "7 -> 15 % ramp 1000-4000 s; stuck at fault-free"
    assert labels["diag_false_alarm"] == "7 %; reports 15 % from 500 s"
    assert labels["nominal7"] == "7 %; correct diagnosis"
    assert diagnosis_labels("table1") is None
    st = load_study("diagnosis")
    assert describe_error(st.scenarios["incipient"]).endswith("correct diagnosis")


def test_cli_table_writes_the_diagnosis_table(tmp_path):
    from wtftc.cli import app

    (tmp_path / "configs" / "studies").mkdir(parents=True)
    out = tmp_path / "res"
    out.mkdir()
    (tmp_path / "configs" / "studies" / "d.yaml").write_text(
        "name: d\ncontrollers: [aftc, pftc, reference]\nscenarios: [nominal7, diag_bias]\n"
        f"output_dir: {out}\nnormalize: {{controller: aftc, scenario: nominal7}}\nsecondary_normalize: null\n"
    )
    _df().to_csv(out / "metrics.csv", index=False)
    r = CliRunner().invoke(app, ["table", "--study", str(tmp_path / "configs" / "studies" / "d.yaml")])
    assert r.exit_code == 0, r.output
    assert "pftc (2.00 x)" in r.output
    assert (out / "diagnosis_table.md").exists() and (out / "diagnosis_table.csv").exists()


def test_labels_from_a_results_folder(tmp_path):
    """A results folder: the scenarios come from resolved_config.yaml, where every field is dumped."""
    import yaml

    st = load_study("diagnosis")
    dumped = {k: sc.model_dump(mode="json") for k, sc in st.scenarios.items()}
    (tmp_path / "resolved_config.yaml").write_text(yaml.safe_dump({"study": "diagnosis", "scenarios": dumped}))
    assert diagnosis_labels(tmp_path) == diagnosis_labels("diagnosis")
    (tmp_path / "bare").mkdir()
    assert diagnosis_labels(tmp_path / "bare") is None  # no resolved_config.yaml: Table I layout
