"""Reliability (issue 15, and issue 16's no-silent-overwrites): sweeps and their folders.

Accepted-then-run-as-something-else (duplicate names), bounded resources (-j cap,
memory refused up front), one sweep per folder (lock), merging of ad-hoc runs,
``metrics.csv`` equal to the finished cases, tables of incomplete studies, and
completion records checked against the data they describe. Short runs (2 s).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml
from _simhelp import RESULTS_ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from wtftc import cli
from wtftc.config import ReferenceControllerConfig, load_scenario
from wtftc.errors import ConfigError, UsageError
from wtftc.params import Turbine
from wtftc.sim.executors import capped_jobs, default_jobs
from wtftc.sim.runner import _record_digest
from wtftc.sim.sweep import (
    check_resources,
    folder_lock,
    folder_status,
    plan_from_config,
    plan_sweep,
    run_sweep,
)

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()
SHORT = "2"


def _plan(out, *, duration=2.0, study="t", controllers=None, seeds=1):
    ctrl = controllers or {"reference": ReferenceControllerConfig()}
    return plan_sweep(study=study, turbine=Turbine(), scenarios={"nominal7": load_scenario("nominal7")},
                      controllers=ctrl, seeds=seeds, root_entropy=7, duration=duration, out_dir=out, root=RESULTS_ROOT)


def _env():
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("WTFTC_CONFIG_DIR", None)
    return env


def _wtftc(*args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", "wtftc.cli", *args], cwd=cwd, env=_env(),
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("WTFTC_CONFIG_DIR", raising=False)
    return tmp_path


# ----------------------------------------------------------------- class 1: nothing runs as something else


def test_a_file_named_like_a_shipped_controller_is_rejected(in_tmp):
    (in_tmp / "ref.yaml").write_text("name: reference\ntype: reference\nkp: 6.0\n")
    with pytest.raises(ConfigError, match="named 'reference', like another controller"):
        plan_from_config(scenarios=["nominal7"], controllers=["reference", str(in_tmp / "ref.yaml")], duration=1.0, root=RESULTS_ROOT)
    res = runner.invoke(cli.app, ["simulate", "--scenario", "nominal7", "--controller",
                                  f"reference,{in_tmp / 'ref.yaml'}", "--duration", "1"])
    assert res.exit_code == 2 and "--controller:" in res.output, res.output
    (in_tmp / "n7.yaml").write_text("preset: nominal7\nname: nominal7\nseed: 3\n")
    res = runner.invoke(cli.app, ["simulate", "--scenario", f"nominal7,{in_tmp / 'n7.yaml'}",
                                  "--controller", "reference", "--duration", "1"])
    assert res.exit_code == 2 and "--scenario:" in res.output, res.output
    assert not (in_tmp / "results").exists()


# ----------------------------------------------------------------- class 4: resources


def test_jobs_are_capped_by_cases_and_cpus():
    assert capped_jobs(1000, 2) == (min(2, default_jobs()), capped_jobs(1000, 2)[1])
    n, why = capped_jobs(1000, 2)
    assert n <= 2 and "capped" in why
    assert capped_jobs(None, 1000)[0] == default_jobs()
    assert capped_jobs(1, 10) == (1, None)


def test_a_sweep_that_cannot_fit_in_memory_is_refused_up_front(tmp_path):
    plan = _plan(tmp_path / "o", duration=2.0)
    check_resources(plan, 1)  # fits
    with pytest.raises(ConfigError, match=r"duration: .* needs about .*limit: at most"):
        check_resources(plan, 1, memory=1e6)
    with pytest.raises(ConfigError, match="--duration: too long"):
        plan_from_config(scenarios=["nominal7"], controllers=["reference"], duration=1e9, root=RESULTS_ROOT)
    with pytest.raises(ConfigError, match="--seeds: out of range"):
        plan_from_config(scenarios=["nominal7"], controllers=["reference"], duration=1.0, seeds=10**30, root=RESULTS_ROOT)
    assert not (tmp_path / "o").exists()


def test_cli_refuses_huge_durations_with_exit_2(in_tmp, monkeypatch):
    import wtftc.control.pi_tuning as pt
    import wtftc.control.torque as tq

    # as in a fresh process: the PI tuning, the optimal gain and the start pitch are not known yet, so planning
    # computes them; a refused run must not leave their records behind (wtftc._store.deferred_writes)
    monkeypatch.setattr(pt, "_CACHE", {})
    monkeypatch.setattr(tq, "_GAINS", {})
    import wtftc.control.pi as pi

    monkeypatch.setattr(pi, "_START_PITCHES", {})  # the PI's starting pitch too (pi.start_pitch)
    for d in ("1e9", "inf", "nan", "0", "-5"):
        res = runner.invoke(cli.app, ["simulate", "--scenario", "nominal7", "--controller", "reference",
                                      "--duration", d])
        assert res.exit_code == 2, (d, res.output)
        assert "internal error" not in res.output
    # what fits is decided by the memory estimate, before any worker starts
    import wtftc.sim.sweep as sweep

    monkeypatch.setattr(sweep, "available_memory", lambda: 2e8)
    res = runner.invoke(cli.app, ["simulate", "--scenario", "nominal7", "--controller", "reference",
                                  "--duration", "50000"])
    assert res.exit_code == 2 and "GiB" in res.output and "limit: at most" in res.output, res.output
    assert not (in_tmp / "results").exists()


# ----------------------------------------------------------------- class 5: shared folders


def test_one_sweep_per_folder_names_the_holder(tmp_path):
    out = tmp_path / "o"
    with folder_lock(out):
        with pytest.raises(UsageError, match=f"pid {os.getpid()}"):
            run_sweep(_plan(out))
        r = _wtftc("simulate", "--scenario", "nominal7", "--controller", "reference", "--duration", SHORT,
                   "--out", str(out), cwd=tmp_path)
        assert r.returncode == 2 and f"pid {os.getpid()}" in r.stderr and "Traceback" not in r.stderr, r.stderr
    s = run_sweep(_plan(out))  # the lock is free again
    assert s.ran == 1


def test_another_study_into_the_same_folder_is_refused_and_ad_hoc_runs_merge(tmp_path):
    out = tmp_path / "o"
    run_sweep(_plan(out, study="a"))
    before = (out / "resolved_config.yaml").read_text(), (out / "metrics.csv").read_text()
    with pytest.raises(UsageError, match="holds the results of study 'a'"):
        run_sweep(_plan(out, study="b"))
    assert ((out / "resolved_config.yaml").read_text(), (out / "metrics.csv").read_text()) == before
    # the same study at another duration: a second case, the first one kept
    s = run_sweep(_plan(out, study="a", duration=3.0))
    assert s.ran == 1
    df = pd.read_csv(out / "metrics.csv")
    assert sorted(df.case_id) == ["nominal7-2s__reference__s000", "nominal7-3s__reference__s000"]
    doc = yaml.safe_load((out / "resolved_config.yaml").read_text())
    assert sorted(c["case_id"] for c in doc["cases"]) == sorted(df.case_id)


def test_ad_hoc_cli_runs_never_replace_each_other(tmp_path):
    base = ["simulate", "--scenario", "nominal7", "--controller", "reference"]
    assert _wtftc(*base, "--duration", "2", cwd=tmp_path).returncode == 0
    assert _wtftc(*base, "--duration", "3", cwd=tmp_path).returncode == 0
    df = pd.read_csv(tmp_path / "results" / "simulate" / "metrics.csv")
    assert sorted(df.case_id) == ["nominal7-2s__reference__s000", "nominal7-3s__reference__s000"]
    assert sorted(df.duration) == [2.0, 3.0]


def test_metrics_csv_always_equals_the_finished_cases(tmp_path):
    out = tmp_path / "o"
    run_sweep(_plan(out, seeds=2))
    good = pd.read_csv(out / "metrics.csv")
    (out / "metrics.csv").write_bytes(os.urandom(500))  # random bytes
    st = folder_status(out)
    assert not st.csv_in_sync and st.complete
    s = run_sweep(_plan(out, seeds=2))  # a resume repairs it before anything runs
    assert s.ran == 0
    pd.testing.assert_frame_equal(pd.read_csv(out / "metrics.csv"), good)


def test_table_of_an_incomplete_study_says_so_and_exits_2(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "o"
    plan = plan_sweep(study="t", turbine=Turbine(), scenarios={"nominal7": load_scenario("nominal7"),
                                                               "fault15": load_scenario("fault15")},
                      controllers={"aftc": ReferenceControllerConfig(name="aftc"),
                                   "reference": ReferenceControllerConfig()},
                      seeds=1, root_entropy=7, duration=2.0, out_dir=out, root=RESULTS_ROOT)
    run_sweep(plan)
    res = runner.invoke(cli.app, ["table", "--study", str(out)])
    assert res.exit_code == 0, res.output
    (out / "cases" / f"{plan.cases[0].case_id}.done.json").unlink()
    res = runner.invoke(cli.app, ["table", "--study", str(out)])
    assert res.exit_code == 2 and "study incomplete: 1 of 4 case(s) not finished" in res.output, res.output
    assert "rebuilt it" in res.output  # metrics.csv held the deleted case: repaired
    res = runner.invoke(cli.app, ["table", "--study", str(out), "--partial"])
    assert res.exit_code == 0 and "PARTIAL" in res.output, res.output
    (out / "metrics.csv").write_bytes(b"\x00\xff" * 100)
    shutil.rmtree(out / "cases")
    res = runner.invoke(cli.app, ["table", "--study", str(out)])
    assert res.exit_code == 2 and "metrics.csv" in res.output and "internal error" not in res.output, res.output


# ----------------------------------------------------------------- class 6: records checked against the data


def test_tampered_completion_records_are_rerun(tmp_path):
    out = tmp_path / "o"
    run_sweep(_plan(out, seeds=3))
    recs = sorted((out / "cases").glob("*.done.json"))
    # 1. a hand-edited metric in the record (the checksum of the record no longer matches)
    r0 = json.loads(recs[0].read_text())
    r0["row"]["ise_omega_g"] = 0.0
    recs[0].write_text(json.dumps(r0))
    # 2. a consistent-looking record (checksum recomputed) that describes other data
    r1 = json.loads(recs[1].read_text())
    r1["row"]["ise_omega_g"] = 0.0
    r1["record_sha256"] = _record_digest(r1)
    recs[1].write_text(json.dumps(r1))
    # 3. another case's series and record copied in (same bytes, so the h5 checksum matches)
    r2 = json.loads(recs[0].with_name(recs[2].name).read_text())
    src = json.loads(recs[0].read_text())
    shutil.copy(out / "cases" / f"{src['case_id']}.h5", out / "cases" / f"{r2['case_id']}.h5")
    r2["h5_sha256"] = src["h5_sha256"]
    r2["record_sha256"] = _record_digest(r2)
    recs[2].write_text(json.dumps(r2))
    s = run_sweep(_plan(out, seeds=3))
    assert s.ran == 3, s.rerun_reasons
    assert set(s.rerun_reasons.values()) == {"corrupt record", "record mismatch"}
    df = pd.read_csv(out / "metrics.csv")
    assert (df.ise_omega_g > 0).all()


# ----------------------------------------------------------------- property: CLI arguments


option_values = st.one_of(
    st.sampled_from(["", "0", "-1", "1e9", "nan", "inf", "abc", "../../x", "/dev/null", "nominal7,nominal7",
                     "reference,reference", "reference_scheduled", ",", "tcp://h:1x", "nominal7@12", "table1", "1" * 30]),
    st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=10),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(opts=st.lists(st.tuples(st.sampled_from(["--scenario", "--controller", "--duration", "--seeds", "-j",
                                                  "--study", "--executor", "--scheduler"]), option_values),
                     min_size=1, max_size=4))
def test_simulate_arguments_give_exit_0_or_2(in_tmp, opts):
    # A run stores the PI tunings and the torque law's gain in its results root (here the temporary
    # cwd) unless this process already holds them. They are not this test's subject: hold them
    # first for every PI the generated arguments can name. Otherwise the outcome depends on which
    # examples Hypothesis draws and on the tests that ran before in this process (run alone, or with
    # an example naming reference_scheduled, it failed on results/controllers/tuning).
    # The same holds for the PI's starting pitch at each scenario's initial wind (pi.start_pitch): both
    # scenarios the generated values can reach, nominal7 and (through --study table1) fault15.
    plan_from_config(scenarios=["nominal7", "fault15"], controllers=["reference", "reference_scheduled"],
                     duration=1.0, root=RESULTS_ROOT)
    args = ["simulate"]
    for k, v in opts:
        if k == "--seeds" and v.strip().isdigit() and 3 < int(v) <= 10000:
            v = "3"  # accepted: keep the run short (larger counts are refused, tested above)
        args += [k, v]
    if "--duration" not in args:
        args += ["--duration", "0.5"]
    if "--controller" not in args:  # never the study's LPV controllers (a synthesis)
        args += ["--controller", "reference"]
    args += ["--out", str(in_tmp / "out")]
    sentinel = in_tmp.parent / f"{in_tmp.name}-outside"
    res = runner.invoke(cli.app, args)
    out = res.output
    assert res.exit_code in (0, 2), f"{args}: exit {res.exit_code}\n{out}\n{res.exception!r}"
    assert "internal error" not in out and "Traceback" not in out, out
    written = {p.relative_to(in_tmp).parts[0] for p in in_tmp.rglob("*")}
    assert written <= {"out"}, written
    assert not sentinel.exists()


def test_an_empty_name_list_is_not_the_study_default(in_tmp):
    for opt in ("--scenario", "--controller"):
        res = runner.invoke(cli.app, ["simulate", opt, " , ", "--duration", "1"])
        assert res.exit_code == 2 and f"{opt}: no names given" in res.output, res.output
    assert not (in_tmp / "results").exists()


def test_table_repairs_a_damaged_metrics_csv_from_the_records(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "o"
    plan = plan_sweep(study="t", turbine=Turbine(), scenarios={"nominal7": load_scenario("nominal7"),
                                                               "fault15": load_scenario("fault15")},
                      controllers={"aftc": ReferenceControllerConfig(name="aftc")},
                      seeds=1, root_entropy=7, duration=2.0, out_dir=out, root=RESULTS_ROOT)
    run_sweep(plan)
    good = (out / "metrics.csv").read_bytes()
    (out / "metrics.csv").write_bytes(os.urandom(400))
    res = runner.invoke(cli.app, ["table", "--study", str(out)])
    assert res.exit_code == 0 and "rebuilt it" in res.output, res.output
    assert (out / "metrics.csv").read_bytes() == good


def test_an_output_folder_that_is_a_file_is_exit_2(in_tmp):
    (in_tmp / "f").write_text("x")
    res = runner.invoke(cli.app, ["simulate", "--scenario", "nominal7", "--controller", "reference",
                                  "--duration", "1", "--out", str(in_tmp / "f")])
    assert res.exit_code == 2 and "--out:" in res.output and "internal error" not in res.output, res.output
    assert (in_tmp / "f").read_text() == "x"
