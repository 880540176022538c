"""Sweeps: deterministic seeds, -j1 == -jN, resume after interruption, corruption checks."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _simhelp import RESULTS_ROOT

from wtftc.config import ReferenceControllerConfig, load_scenario
from wtftc.params import Turbine
from wtftc.sim.executors import LocalPoolExecutor, SerialExecutor
from wtftc.sim.runner import case_seed
from wtftc.sim.sweep import plan_sweep, run_sweep

TURBINE = Turbine()
METRICS = ["ise_omega_g", "ise_beta_dot", "rms_speed_error", "max_overspeed", "mean_power", "pitch_travel"]
REPO = Path(__file__).resolve().parents[1]


def _plan(out, *, duration=8.0, seeds=2, controllers=None, study="t"):
    ctrl = controllers or {
        "reference": ReferenceControllerConfig(),
        "scheduled": ReferenceControllerConfig(name="scheduled", scheduled=True),
    }
    scen = {"nominal7": load_scenario("nominal7"), "fault15": load_scenario("fault15")}
    return plan_sweep(
        study=study, turbine=TURBINE, scenarios=scen, controllers=ctrl, seeds=seeds,
        root_entropy=1234, duration=duration, out_dir=out, root=RESULTS_ROOT
    )


def _metrics(path) -> pd.DataFrame:
    df = pd.read_csv(Path(path) / "metrics.csv", dtype={"seed": str})
    return df.set_index("case_id")[["seed", "status", *METRICS]].sort_index()


def test_case_seed_depends_only_on_the_case_identity():
    n7, f15 = load_scenario("nominal7"), load_scenario("fault15")
    assert case_seed(1, n7, 0) == case_seed(1, n7, 0)
    assert case_seed(1, n7, 0) != case_seed(1, n7, 1)
    assert case_seed(1, n7, 0) != case_seed(2, n7, 0)
    # same wind model: the same realisation at 7 % and 15 % (paired comparison)
    assert case_seed(1, n7, 0) == case_seed(1, f15, 0)
    windier = n7.model_copy(update={"wind": n7.wind.model_copy(update={"turbulence_intensity": 0.2})})
    assert case_seed(1, n7, 0) != case_seed(1, windier, 0)


def test_plan_order_does_not_change_the_seeds(tmp_path):
    a = _plan(tmp_path / "a")
    scen = {"fault15": load_scenario("fault15"), "nominal7": load_scenario("nominal7")}
    b = plan_sweep(study="t", turbine=TURBINE, scenarios=scen, controllers={"reference": ReferenceControllerConfig()},
                   seeds=2, root_entropy=1234, duration=8.0, out_dir=tmp_path / "b", root=RESULTS_ROOT)
    sa = {c.case_id: (c.seed, c.config_hash) for c in a.cases}
    for c in b.cases:
        assert sa[c.case_id] == (c.seed, c.config_hash)


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    summary = run_sweep(_plan(out), SerialExecutor())
    assert summary.failed == 0 and summary.ran == 8
    return out


def test_pool_is_bit_identical_to_serial(serial_run, tmp_path):
    ex = LocalPoolExecutor(2)
    try:
        summary = run_sweep(_plan(tmp_path), ex)
    finally:
        ex.close()
    assert summary.ran == 8
    pd.testing.assert_frame_equal(_metrics(tmp_path), _metrics(serial_run), check_exact=True)
    assert (tmp_path / "resolved_config.yaml").exists()
    assert "root_entropy: '1234'" in (tmp_path / "resolved_config.yaml").read_text()


def test_rerun_skips_finished_and_redoes_corrupt_and_stale(serial_run, tmp_path):
    import shutil

    shutil.copytree(serial_run, tmp_path / "r")
    out = tmp_path / "r"
    s = run_sweep(_plan(out), SerialExecutor())
    assert (s.ran, s.skipped) == (0, 8)
    # corrupt one series file, delete another's record
    h5 = sorted((out / "cases").glob("*.h5"))
    h5[0].write_bytes(h5[0].read_bytes()[:-100] + b"x" * 100)
    (out / "cases" / (h5[1].stem + ".done.json")).unlink()
    s = run_sweep(_plan(out), SerialExecutor())
    assert (s.ran, s.skipped) == (2, 6)
    assert s.rerun_reasons == {h5[0].stem: "corrupt series"}
    pd.testing.assert_frame_equal(_metrics(out), _metrics(serial_run), check_exact=True)
    # a changed controller makes its cases stale
    ctrl = {"reference": ReferenceControllerConfig(kp=5.0),
            "scheduled": ReferenceControllerConfig(name="scheduled", scheduled=True)}
    s = run_sweep(_plan(out, controllers=ctrl), SerialExecutor())
    assert s.ran == 4 and set(s.rerun_reasons.values()) == {"stale"}


def test_sigkill_of_a_worker_loses_nothing(serial_run, tmp_path):
    ex = LocalPoolExecutor(2)
    killed = []

    def progress(p):
        if p.case_id is not None and not killed:
            pid = ex.worker_pids()[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    try:
        summary = run_sweep(_plan(tmp_path), ex, progress=progress)
    finally:
        ex.close()
    assert killed and summary.failed == 0 and summary.ran == 8
    pd.testing.assert_frame_equal(_metrics(tmp_path), _metrics(serial_run), check_exact=True)


def _default_sigint() -> None:
    """In the child before exec: SIGINT at its default. A process that inherits SIGINT ignored
    (a POSIX background job, or a pytest-xdist worker where some code ignored it) keeps it
    ignored, and Python then installs no KeyboardInterrupt handler: the CLI rightly honours that,
    so the test must not depend on what its own process inherited."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _cli(*args, **kw):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.Popen([sys.executable, "-m", "wtftc.cli", *args], cwd=kw.get("cwd", REPO), env=env,
                            preexec_fn=_default_sigint,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_sigint_to_the_parent_then_resume_equals_uninterrupted(tmp_path):
    args = ["simulate", "--scenario", "nominal7,fault15", "--controller", "reference",
            "--duration", "5000", "--seeds", "4", "-j", "2"]  # ~0.6 s a case: a SIGINT lands mid-sweep even on a loaded CI machine
    ref = _cli(*args, "--out", str(tmp_path / "ref"))
    assert ref.wait(timeout=600) == 0, ref.stderr.read()
    out = tmp_path / "int"
    p = _cli(*args, "--out", str(out))
    deadline = time.time() + 300
    while time.time() < deadline and len(list((out / "cases").glob("*.done.json"))) < 2:
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    rc = p.wait(timeout=120)
    done = len(list((out / "cases").glob("*.done.json")))
    assert rc == 130, p.stderr.read()
    assert 2 <= done < 8, "interrupt came too late to test a resume"
    assert not list((out / "cases").glob(".*.tmp")), "a temp file was left behind"
    p2 = _cli(*args, "--out", str(out))
    assert p2.wait(timeout=600) == 0
    assert f"{done} of 8 cases already finished" in p2.stderr.read()
    pd.testing.assert_frame_equal(_metrics(out), _metrics(tmp_path / "ref"), check_exact=True)


@pytest.mark.dask
def test_dask_local_cluster_is_bit_identical(serial_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    from wtftc.sim.executors import DaskExecutor

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None, processes=True) as cluster:
        ex = DaskExecutor(cluster.scheduler_address)
        try:
            summary = run_sweep(_plan(tmp_path), ex)
        finally:
            ex.close()
    assert summary.ran == 8 and summary.failed == 0
    pd.testing.assert_frame_equal(_metrics(tmp_path), _metrics(serial_run), check_exact=True)
    assert np.all(_metrics(tmp_path).status == "ok")


def test_an_interrupt_right_after_a_case_is_stored_keeps_metrics_csv_in_sync(tmp_path, monkeypatch):
    """The race the SIGTERM test hit once: a record written, then the interrupt before its row is
    taken. metrics.csv must still hold exactly the folder's finished records."""
    from wtftc.sim import sweep
    from wtftc.sim.sweep import folder_status

    real = sweep.store_outcome
    calls = []

    def store_then_interrupt(outcome, cases_dir):
        real(outcome, cases_dir)
        calls.append(outcome.case_id)
        if len(calls) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "store_outcome", store_then_interrupt)
    out = tmp_path / "o"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(_plan(out, duration=2.0), SerialExecutor())
    st = folder_status(out)
    assert len(st.finished) == 2 and st.csv_in_sync, (sorted(st.finished), st)


def test_metrics_csv_is_left_alone_only_while_its_sidecar_matches(tmp_path):
    """write_metrics_csv (issue 17): the same rows leave the file untouched (no pandas needed); other
    rows, an edited file or a missing sidecar write it again, byte for byte what pandas writes."""
    import math

    from wtftc.sim.runner import ROW_COLUMNS
    from wtftc.sim.sweep import write_metrics_csv

    rows = [{c: (f"case{i}" if c == "case_id" else 0.1 * (i + 1)) for c in ROW_COLUMNS} for i in range(3)]
    rows[1][ROW_COLUMNS[-1]] = math.nan
    path = tmp_path / "metrics.csv"
    write_metrics_csv(rows, path)
    want = pd.DataFrame(rows, columns=list(ROW_COLUMNS)).to_csv(index=False, float_format="%.17g").encode()
    assert path.read_bytes() == want
    side = tmp_path / ".metrics.csv.key"
    assert side.is_file()
    stamp = path.stat().st_mtime_ns
    time.sleep(0.01)
    write_metrics_csv(rows, path)  # same rows: left as it is
    assert path.stat().st_mtime_ns == stamp
    path.write_bytes(want[:-5])  # a truncated (or edited) file is written again
    write_metrics_csv(rows, path)
    assert path.read_bytes() == want
    side.unlink()  # no sidecar: written again
    path.write_bytes(b"x")
    write_metrics_csv(rows, path)
    assert path.read_bytes() == want
    rows[0][ROW_COLUMNS[-1]] = 2.5  # other rows
    write_metrics_csv(rows, path)
    assert path.read_bytes() == pd.DataFrame(rows, columns=list(ROW_COLUMNS)).to_csv(
        index=False, float_format="%.17g").encode()


def _h5(path):
    import h5py

    with h5py.File(path, "r") as f:
        data = {k: f[k][()] for k in f}
        attrs = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in f.attrs.items()}
    return data, attrs


def test_a_case_another_study_finished_is_taken_not_run(serial_run, tmp_path):
    """reuse (issue 17): a case that another study's folder beside --out holds with the same config
    hash is copied, not run; the copy equals a fresh run of the case in its series and metrics, and
    only its study and reused_from attributes differ from the source. A folder of the same study, a
    corrupt source or a stale one (other controller numbers) is never taken from."""
    import shutil

    root = tmp_path / "results"
    shutil.copytree(serial_run, root / "a")  # study "t"
    # the same study beside it: a copy, never taken from
    s = run_sweep(_plan(root / "c"), SerialExecutor(), reuse=True)
    assert (s.ran, s.reused) == (8, 0)
    s = run_sweep(_plan(root / "b", study="u"), SerialExecutor(), reuse=True)
    assert (s.ran, s.reused, s.skipped, s.failed) == (0, 8, 0, 0)
    assert set(s.reused_from.values()) == {"a"}
    fresh = tmp_path / "fresh" / "u"  # the same study run afresh, nothing beside it
    f = run_sweep(_plan(fresh, study="u"), SerialExecutor(), reuse=True)
    assert (f.ran, f.reused) == (8, 0)
    pd.testing.assert_frame_equal(_metrics(root / "b"), _metrics(fresh), check_exact=True)
    got = pd.read_csv(root / "b" / "metrics.csv")
    assert set(got.study) == {"u"}
    for h5 in sorted((fresh / "cases").glob("*.h5")):
        d_new, a_new = _h5(root / "b" / "cases" / h5.name)
        d_fresh, a_fresh = _h5(h5)
        d_src, a_src = _h5(root / "a" / "cases" / h5.name)
        assert d_new.keys() == d_fresh.keys() == d_src.keys()
        for k in d_new:
            np.testing.assert_array_equal(d_new[k], d_fresh[k])
        assert a_new.pop("reused_from") == "a" and a_new["study"] == "u" and a_src["study"] == "t"
        timing = ("wall_time", "kernel_time", "git_sha")
        assert {k: v for k, v in a_new.items() if k not in timing} == {k: v for k, v in a_fresh.items()
                                                                      if k not in timing}
        assert {k: v for k, v in a_new.items() if k != "study"} == {k: v for k, v in a_src.items() if k != "study"}
    # without reuse every case runs
    s = run_sweep(_plan(root / "d", study="v"), SerialExecutor(), reuse=False)
    assert (s.ran, s.reused) == (8, 0)
    # a corrupt source series is not taken (b and d are sources too, so corrupt the case in all)
    victim = sorted((root / "a" / "cases").glob("*.h5"))[0]
    for folder in ("a", "b", "c", "d"):
        h5 = root / folder / "cases" / victim.name
        h5.write_bytes(h5.read_bytes()[:-100] + b"x" * 100)
    s = run_sweep(_plan(root / "e", study="w"), SerialExecutor(), reuse=True)
    assert (s.ran, s.reused) == (1, 7) and victim.stem not in s.reused_from
    # other controller numbers: another config hash, nothing to take
    ctrl = {"reference": ReferenceControllerConfig(kp=5.0)}
    s = run_sweep(_plan(root / "f", study="x", controllers=ctrl), SerialExecutor(), reuse=True)
    assert (s.ran, s.reused) == (4, 0)


def test_cli_reuses_another_studys_case_unless_told_not_to(tmp_path):
    """wtftc simulate (issue 17): the second study takes the first one's case (same config hash) and
    says so; --no-reuse runs it again; the HDF5 names the folder it came from."""
    import h5py
    from typer.testing import CliRunner

    from wtftc.cli import app

    for name in ("s1", "s2", "s3"):
        (tmp_path / f"{name}.yaml").write_text(
            f"name: {name}\nturbine: sloth2010\ncontrollers: [reference]\nscenarios: [nominal7]\nseeds: 1\n"
            "root_seed: 7\nduration: 20.0\nnormalize: {controller: reference, scenario: nominal7}\nsecondary_normalize: null\n"
            f"decimation: 10\noutput_dir: {tmp_path / 'results' / name}\n")

    def run(name, *extra):
        res = CliRunner().invoke(app, ["simulate", "--study", str(tmp_path / f"{name}.yaml"), "-j", "1", *extra])
        assert res.exit_code == 0, res.output
        return res.stdout

    assert "1 run, 0 already done" in run("s1")
    assert "0 run, 1 reused, 0 already done" in run("s2")
    assert "1 run, 0 already done" in run("s3", "--no-reuse")
    with h5py.File(tmp_path / "results" / "s2" / "cases" / "nominal7__reference__s000.h5", "r") as f:
        assert (f.attrs["reused_from"], f.attrs["study"]) == ("s1", "s2")
    with h5py.File(tmp_path / "results" / "s3" / "cases" / "nominal7__reference__s000.h5", "r") as f:
        assert "reused_from" not in f.attrs and f.attrs["study"] == "s3"


def test_cli_runs_several_studies_in_one_call(tmp_path):
    """wtftc simulate --study a,b (issue 17, make table1): the studies run one after the other in one
    worker pool, each into its own folder, the second taking the first one's case; an override that
    would apply to both, or two studies writing one folder, is refused with exit 2 before anything runs."""
    from typer.testing import CliRunner

    from wtftc.cli import app

    def study(name, folder):
        path = tmp_path / f"{name}.yaml"
        path.write_text(
            f"name: {name}\nturbine: sloth2010\ncontrollers: [reference]\nscenarios: [nominal7]\nseeds: 1\n"
            "root_seed: 7\nduration: 20.0\nnormalize: {controller: reference, scenario: nominal7}\n"
            f"secondary_normalize: null\ndecimation: 10\noutput_dir: {tmp_path / 'results' / folder}\n")
        return str(path)

    a, b, c = study("a", "a"), study("b", "b"), study("c", "a")
    res = CliRunner().invoke(app, ["simulate", "--study", f"{a},{b}", "-j", "2"])
    assert res.exit_code == 0, res.output
    assert "1 run, 0 already done" in res.stdout and "0 run, 1 reused, 0 already done" in res.stdout
    for name in ("a", "b"):
        assert pd.read_csv(tmp_path / "results" / name / "metrics.csv").study.tolist() == [name]
    for args, want in (([f"{a},{b}", "--seeds", "2"], "--seeds: overrides one study"),
                       ([f"{a},{c}"], "both write"), ([f"{a},{a}"], "named more than once")):
        res = CliRunner().invoke(app, ["simulate", "--study", *args])
        assert res.exit_code == 2 and want in res.output, res.output
    assert not (tmp_path / "results" / "c").exists()


def test_the_table1_bench_runs_the_makefile_recipe():
    """bench/bench_table1.py reads make table1's recipe from the Makefile: one simulate for the six
    studies (with case sharing), against the recipe before (one simulate per study, every case run)."""
    from bench.bench_table1 import STUDIES, recipe_before, recipe_today

    today = [c for c in recipe_today() if "simulate" in c]
    assert len(today) == 1 and today[0][-1] == ",".join(STUDIES) and "--no-reuse" not in today[0]
    make = (REPO / "Makefile").read_text()
    assert "wtftc simulate --study $(TABLE1_STUDIES)" in make
    before = [c for c in recipe_before() if "simulate" in c]
    assert [c[c.index("--study") + 1] for c in before] == ["table1", "table1_seeds", "constant_winds",
                                                            "discretization", "discretization_seeds", "airsweep"]
    assert all(c[-1] == "--no-reuse" for c in before)
    others = [c[1:] for c in recipe_today() if "simulate" not in c]
    assert others == [c[1:] for c in recipe_before() if "simulate" not in c]


def test_the_table1_floor_counts_a_copied_case_once(tmp_path):
    """bench_table1.kernel_floor: the kernel time of the cases a recipe ran, each config hash once
    (a case that a later study copied was not run again), split into Tustin LPV, ZOH LPV and PI."""
    import json

    from bench.bench_table1 import kernel_floor

    def rec(study, case, h, ctrl, kind, kt):
        d = tmp_path / "results" / study / "cases"
        d.mkdir(parents=True, exist_ok=True)
        row = {"config_hash": h, "controller": ctrl, "controller_type": kind, "kernel_time": kt}
        (d / f"{case}.done.json").write_text(json.dumps({"case_id": case, "row": row}))

    rec("table1_seeds", "a", "h1", "aftc", "lpv", 1.0)
    rec("table1", "a", "h1", "aftc", "lpv", 1.0)  # the copy of the case above
    rec("discretization", "b", "h2", "aftc_zoh", "lpv", 2.5)
    rec("airsweep", "c", "h3", "reference", "pi", 0.25)
    rec("not_a_table1_study", "d", "h4", "aftc", "lpv", 9.0)
    n, total, kinds = kernel_floor(tmp_path)
    assert (n, total) == (3, 3.75)
    assert kinds == {"Tustin LPV": 1.0, "ZOH LPV": 2.5, "PI": 0.25}


def test_the_pool_submits_cases_with_the_same_wind_and_noise_back_to_back():
    """executors.inputs_together (issue 17): grouped by wind model, seed and duration, the groups in
    the order of their first case, plan order inside each; nothing lost or repeated."""
    from wtftc.sim.executors import inputs_together

    plan = _plan(Path("/nonexistent"), seeds=3)
    got = inputs_together(plan.cases)
    assert sorted(c.case_id for c in got) == sorted(c.case_id for c in plan.cases)
    seeds = [c.seed for c in got]
    assert [s for i, s in enumerate(seeds) if i == 0 or s != seeds[i - 1]] == list(dict.fromkeys(
        c.seed for c in plan.cases))  # each seed's cases back to back, in first-seen order
    pos = {c.case_id: i for i, c in enumerate(plan.cases)}
    for s in set(seeds):
        ids = [pos[c.case_id] for c in got if c.seed == s]
        assert ids == sorted(ids)


def test_the_table1_bench_rebuilds_the_recipe_the_target_was_set_against(tmp_path):
    """bench_table1.recipe_at_filing: today's commands on the five studies of issue 17's filing, their
    controllers written where the config search finds them first; discretization_seeds and its plot
    left out."""
    import yaml

    from bench.bench_table1 import FILING_CONTROLLERS, recipe_at_filing, recipe_today

    cmds = recipe_at_filing(tmp_path)
    sims = [c for c in cmds if "simulate" in c]
    assert len(sims) == 1 and sims[0][-1] == "table1,table1_seeds,constant_winds,discretization,airsweep"
    assert not any("tustin_zoh_pairs.py" in " ".join(c) for c in cmds)
    assert len(cmds) == len(recipe_today()) - 1
    for name, ctrls in FILING_CONTROLLERS.items():
        doc = yaml.safe_load((tmp_path / "configs" / "studies" / f"{name}.yaml").read_text())
        assert doc["controllers"] == ctrls and doc["name"] == name
