"""The Python API (wtftc.api): CLI parity, reprs, views, results metadata, deprecations.

Only the reference PI here (no synthesis); the LPV parts are in test_api_lpv.py.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
from _doctest_help import run_doctests

import wtftc
from wtftc.metrics import METRIC_COLUMNS, METRIC_UNITS

ROOT = Path(__file__).resolve().parents[1]


def _wtftc(*args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "wtftc.cli", *args], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=900)


@pytest.fixture(scope="module")
def cli_case(tmp_path_factory):
    """A CLI run of nominal7 x reference, 20 s, 2 seeds, in a folder of its own."""
    d = tmp_path_factory.mktemp("cli")
    r = _wtftc("simulate", "--scenario", "nominal7", "--controller", "reference", "--duration", "20",
               "--seeds", "2", "-j", "1", cwd=d)
    assert r.returncode == 0, r.stderr
    return d, d / "results" / "simulate"


def test_cli_case_and_python_call_give_bit_identical_metrics(cli_case):
    _, out = cli_case
    df = pd.read_csv(out / "metrics.csv", dtype={"seed": str})
    for k in (0, 1):
        row = df[df.seed_index == k].iloc[0]
        r = wtftc.simulate("nominal7", "reference", duration=20.0, seed=k)
        assert r.case_id == row.case_id
        assert str(r.seed) == row.seed
        for m in METRIC_COLUMNS:
            assert r.metrics[m].value == row[m], (k, m)  # exact: the CSV is written with %.17g
            assert r.metrics[m].unit == METRIC_UNITS[m]
    # the seed index matters (guards the comparison above against comparing a constant)
    r1 = wtftc.simulate("nominal7", "reference", duration=20.0, seed=1)
    assert r1.metrics["ise_omega_g"].value != df[df.seed_index == 0].iloc[0].ise_omega_g


def test_config_objects_are_accepted_and_bad_input_names_the_allowed_values():
    sc = wtftc.load_scenario("nominal7")
    cfg = wtftc.load_controller_config("reference")
    a = wtftc.simulate(sc, cfg, duration=3.0)
    b = wtftc.simulate("nominal7", "reference", duration=3.0)
    assert a.metrics == b.metrics
    with pytest.raises(wtftc.ConfigError, match="did you mean 'nominal7'"):
        wtftc.simulate("nominal8", "reference")
    with pytest.raises(wtftc.ConfigError, match="reference"):
        wtftc.simulate("nominal7", "referense")
    with pytest.raises(ValueError, match="seed index"):
        wtftc.simulate("nominal7", "reference", seed=-1)
    with pytest.raises(ValueError, match="duration"):
        wtftc.simulate("nominal7", "reference", duration=0.0)
    with pytest.raises(TypeError, match="scenario"):
        wtftc.simulate(7, "reference")


def test_short_reprs_and_views():
    r = wtftc.simulate("nominal7", "reference", duration=5.0, seed=0)
    for obj in (r, r.result):
        text = repr(obj)
        assert len(text) < 300 and "ise_omega_g" in text and "rad^2/s" in text
    assert r.status == "ok" and set(r.metrics) == set(METRIC_UNITS)
    df = r.to_pandas()
    assert df.index.name == "t" and np.array_equal(df.index.to_numpy(), r.t)
    assert df.attrs["units"]["beta_1"] == "rad" and df.attrs["units"]["P_g"] == "W"
    assert np.array_equal(df["beta_2"].to_numpy(), r.beta[:, 1])
    assert "v_hat" not in df.columns  # the PI has no wind estimator
    fig = r.plot()
    assert len(fig.axes) == 3 and fig.axes[0].get_title() == r.case_id
    pytest.importorskip("xarray")
    ds = r.to_xarray()
    assert ds["omega_g"].attrs["units"] == "rad/s" and ds["beta"].dims == ("t", "blade")
    assert ds.attrs["case_id"] == r.case_id


def test_to_xarray_without_xarray_names_the_extra(monkeypatch):
    r = wtftc.simulate("nominal7", "reference", duration=2.0)
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ImportError, match=r"wtftc\[xarray\]"):
        r.to_xarray()


def test_load_results_units_and_sidecar(cli_case):
    _, out = cli_case
    df = wtftc.load_results(out)
    assert df.attrs["units"]["ise_omega_g"] == "rad^2/s" and df.attrs["units"]["air_content_pct"] == "%"
    side = json.loads((out / "metrics.units.json").read_text())
    assert set(side) == set(pd.read_csv(out / "metrics.csv").columns)  # one unit per column, plain CSV
    assert side["ise_beta_dot"] == "deg^2/s" and side["wall_time"] == "s" and side["case_id"] == ""


def test_case_file_metadata(cli_case):
    _, out = cli_case
    path = next((out / "cases").glob("*__s000.h5"))
    with h5py.File(path, "r") as f:
        assert f["t"].attrs["units"] == "s" and f["t"].attrs["standard_name"] == "time"
        assert f["t"].is_scale and f["omega_g"].dims[0][0] == f["t"]
        assert f["beta"].dims[1][0] == f["blade"]
        assert f["omega_g"].attrs["units"] == "rad/s" and "unit" not in f["omega_g"].attrs
        assert f.attrs["sample_time_s"] == 0.01 and f.attrs["stored_sample_time_s"] == pytest.approx(0.1)
        assert np.allclose(np.diff(f["t"][()]), f.attrs["stored_sample_time_s"])
        versions = json.loads(f.attrs["library_versions"])
        assert versions["numpy"] == np.__version__ and "numba" in versions
        sha = f.attrs["git_sha"]
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    assert sha == (head or "unknown")
    res = wtftc.read_case(path)
    assert res.status == "ok" and res.t.size == res.omega_g.size


def test_read_case_reads_old_unit_files_and_rejects_wrong_units(tmp_path, cli_case):
    _, out = cli_case
    src = next((out / "cases").glob("*__s000.h5"))
    old = tmp_path / "old.h5"
    with h5py.File(src, "r") as f, h5py.File(old, "w") as g:
        for name in ("t", "omega_g", "omega_r", "beta", "beta_meas", "beta_ref", "T_g", "P_g", "v_eff",
                     "tower_x", "theta_f_true"):
            ds = g.create_dataset(name, data=f[name][()])
            ds.attrs["unit"] = f[name].attrs["units"]  # the pre-0.2 attribute name
        for k, v in f.attrs.items():
            g.attrs[k] = v
    r = wtftc.read_case(old)
    assert r.v_hat is None and np.array_equal(r.omega_g, wtftc.read_case(src).omega_g)
    with h5py.File(old, "r+") as g:
        g["omega_g"].attrs["unit"] = "rpm"
    with pytest.raises(ValueError, match="omega_g is in 'rpm'"):
        wtftc.read_case(old)


def test_run_study_writes_the_same_files_as_the_cli(tmp_path, monkeypatch, cli_case):
    d, out = cli_case
    study = tmp_path / "mini.yaml"
    study.write_text("name: mini\nturbine: sloth2010\ncontrollers: [reference]\nscenarios: [nominal7]\n"
                     "seeds: 2\nroot_seed: 2010\nduration: 20.0\nnormalize: {controller: reference, "
                     "scenario: nominal7}\nsecondary_normalize: null\ndecimation: 10\noutput_dir: results/mini\n")
    monkeypatch.chdir(tmp_path)
    s = wtftc.run_study(str(study), jobs=1)
    assert "2 cases: 2 ok" in repr(s) and len(repr(s)) < 300
    ours = wtftc.load_results(tmp_path / "results" / "mini")
    cli = pd.read_csv(out / "metrics.csv")
    for m in METRIC_COLUMNS:  # same root seed (2010, as table1), same wind model: same numbers
        assert list(ours[m]) == list(cli[m]), m
    again = wtftc.run_study(str(study), jobs=1)
    assert again.summary.skipped == 2 and again.summary.ran == 0
    with pytest.raises(wtftc.ConfigError, match="local, dask"):
        wtftc.run_study(str(study), executor="slurm")
    for name, reuse in (("mini2", True), ("mini3", False)):  # another study beside it: copied unless told not
        other = tmp_path / f"{name}.yaml"
        other.write_text(study.read_text().replace("mini", name))
        s = wtftc.run_study(str(other), jobs=1, reuse=reuse)
        assert (s.summary.reused, s.summary.ran) == ((2, 0) if reuse else (0, 2)), name
        assert ("2 reused" in repr(s)) == reuse
        assert list(wtftc.load_results(tmp_path / "results" / name)["ise_omega_g"]) == list(ours["ise_omega_g"])


def test_import_is_lazy_and_old_name_warns():
    code = ("import sys, wtftc; heavy = [m for m in ('numba', 'cvxpy', 'pandas', 'matplotlib', 'control') "
            "if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
    with pytest.warns(DeprecationWarning, match="read_controller"):
        f = wtftc.load_controller
        assert callable(f)
        with pytest.raises(Exception):  # noqa: B017 - any error: the file does not exist
            f("no-such-file.h5")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert callable(wtftc.read_controller)  # the new name does not warn
    with pytest.raises(AttributeError):
        wtftc.no_such_thing  # noqa: B018


def test_api_doctests():
    import wtftc.api

    # Controller.to_statespace needs a synthesised controller: run in test_api_lpv.py
    failed, attempted = run_doctests(wtftc.api, skip=("to_statespace",))
    assert attempted >= 10 and failed == 0
