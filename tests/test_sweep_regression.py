"""CI metric regression: a short study against committed baselines (issue 8).

The study: both air contents (scenarios ``nominal7`` and ``fault15`` with their
18 -> 25 -> 18 m/s mean-wind triangle compressed into the run), 300 s, 2 seeds,
every controller that can be built (the rule-tuned reference PI, its
gain-scheduled variant, the benchmark-gain PI ``benchmark_pi``, and the AFTC /
PFTC once they exist). It runs through the same sweep
code as ``make table1``.

The AFTC and PFTC run the controller files committed beside the baseline
(``tests/baselines/controllers/``), not the ones this machine synthesises: SDP
solutions differ across machines (BLAS rounding) by enough to move these metrics
by 1e-4, so those rows would test the synthesising machine rather than the
simulator and the runtime. The synthesis is tested by certificate elsewhere. A
change of the synthesis sources (the files' cache key) fails here with the
instruction to regenerate deliberately.

Its metrics are compared with ``tests/baselines/ci_metrics.csv``. Tolerance:
relative 1e-6 on every metric. The runs are deterministic (same seeds, same
compiled code), so on one machine they match to the last bit; 1e-6 leaves
room for floating-point reassociation across CPUs and numba/LLVM versions,
while any change of the model, the wind, a controller or a metric moves them
by far more. A deliberate change is a visible diff of the CSV:

    WTFTC_UPDATE_BASELINES=1 .venv/bin/pytest tests/test_sweep_regression.py

rewrites the baseline and copies the AFTC and PFTC files of ``results/controllers``
(synthesised first if needed) into ``tests/baselines/controllers`` (then review
``git diff tests/baselines`` and commit both).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _simhelp import RESULTS_ROOT

from wtftc.config import load_controller, load_scenario
from wtftc.params import Turbine
from wtftc.sim.executors import SerialExecutor
from wtftc.sim.sweep import plan_sweep, run_sweep

BASELINE = Path(__file__).parent / "baselines" / "ci_metrics.csv"
FIXTURES = Path(__file__).parent / "baselines" / "controllers"  # the AFTC / PFTC files of the baseline
LPV = ("aftc", "pftc")
DURATION = 300.0
SEEDS = 2
RTOL = 1e-6
METRICS = ["ise_omega_g", "ise_beta_dot", "rms_speed_error", "max_overspeed", "pitch_travel", "mean_power"]
TURBINE = Turbine()


def _scenarios():
    out = {}
    for name in ("nominal7", "fault15"):
        sc = load_scenario(name)
        m = sc.wind.mean
        scale = DURATION / m.times[-1]
        mean = m.model_copy(update={"times": [t * scale for t in m.times]})
        out[name] = sc.model_copy(update={"wind": sc.wind.model_copy(update={"mean": mean})})
    return out


def _fixture_root(base: Path) -> Path:
    """A results root whose ``results/controllers`` holds the committed AFTC and PFTC files.

    With ``WTFTC_UPDATE_BASELINES`` the files come from this checkout's ``results/controllers``
    instead (synthesised if missing) and are copied into :data:`FIXTURES`.
    """
    from wtftc.cache import cache_key, stable_path
    from wtftc.config import synthesis_config
    from wtftc.lpv.store import file_key
    from wtftc.sim.factory import build_controller

    root = base / "root"
    (root / "results" / "controllers" / "cache").mkdir(parents=True)
    for name in LPV:
        cfg = load_controller(name)
        key = cache_key(synthesis_config(cfg), TURBINE)
        src = FIXTURES / f"{name}.h5"
        if os.environ.get("WTFTC_UPDATE_BASELINES"):
            build_controller(cfg, TURBINE, load_scenario("nominal7"), root=RESULTS_ROOT)
            FIXTURES.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(stable_path(name, RESULTS_ROOT), src)
        assert src.is_file(), f"{src} is missing: create it with WTFTC_UPDATE_BASELINES=1"
        assert file_key(src) == key, (
            f"{src} was synthesised by another config or code version (its cache key {file_key(src)}, "
            f"now {key}): the synthesis sources changed. Regenerate it and the baseline deliberately with "
            "WTFTC_UPDATE_BASELINES=1, then review git diff tests/baselines"
        )
        shutil.copyfile(src, root / "results" / "controllers" / "cache" / f"{key}.h5")
        shutil.copyfile(src, stable_path(name, root))
    return root


def test_fixture_root_refuses_a_stale_controller_file(tmp_path, monkeypatch):
    """The committed files are used only while their cache key is the current one: a changed key
    (another code version) fails with the instruction to regenerate, never a silent re-synthesis."""
    import wtftc.cache

    monkeypatch.delenv("WTFTC_UPDATE_BASELINES", raising=False)
    monkeypatch.setattr(wtftc.cache, "code_version", lambda: "another-version")
    with pytest.raises(AssertionError, match="synthesis sources changed"):
        _fixture_root(tmp_path)


@pytest.fixture(scope="module")
def ci_metrics(tmp_path_factory):
    root = _fixture_root(tmp_path_factory.mktemp("ci_root"))
    # the shipped PIs (issue 14): the rule-tuned reference, its scheduled variant, the benchmark gains;
    # the AFTC and PFTC from the committed files
    ctrl = {name: load_controller(name) for name in ("reference", "reference_scheduled", "benchmark_pi", *LPV)}
    plan = plan_sweep(
        study="ci", turbine=TURBINE, scenarios=_scenarios(), controllers=ctrl, seeds=SEEDS,
        root_entropy=2010, duration=DURATION, out_dir=tmp_path_factory.mktemp("ci"), root=root
    )
    summary = run_sweep(plan, SerialExecutor())
    assert summary.failed == 0
    return pd.DataFrame(summary.rows)


@pytest.fixture(scope="module")
def table1_cases(tmp_path_factory):
    """The paper's claims are about Table I: its 5000 s cases (study table1, root seed 2010) for the
    AFTC, the PFTC and the reference PI, about 40 s. Same seeds as `make table1`, so the same numbers."""
    from wtftc.config import load_study

    st = load_study("table1")
    ctrl = {name: load_controller(name) for name in ("aftc", "pftc", "reference")}
    plan = plan_sweep(
        study=st.name, turbine=st.turbine, scenarios={n: load_scenario(n) for n in ("nominal7", "fault15")},
        controllers=ctrl, seeds=1, root_entropy=st.root_seed, duration=st.duration,
        out_dir=tmp_path_factory.mktemp("table1"), root=RESULTS_ROOT,
    )
    summary = run_sweep(plan, SerialExecutor())
    assert summary.failed == 0
    return pd.DataFrame(summary.rows)


def test_ci_metrics_match_the_baseline(ci_metrics):
    cols = ["case_id", "status", *METRICS]
    got = ci_metrics[cols].set_index("case_id").sort_index()
    if os.environ.get("WTFTC_UPDATE_BASELINES"):
        BASELINE.parent.mkdir(parents=True, exist_ok=True)
        got.to_csv(BASELINE, float_format="%.10g")
        pytest.skip(f"baseline rewritten: {BASELINE}")
    assert BASELINE.exists(), "no baseline; create it with WTFTC_UPDATE_BASELINES=1"
    want = pd.read_csv(BASELINE, index_col="case_id").sort_index()
    new = sorted(set(got.index) - set(want.index))
    gone = sorted(set(want.index) - set(got.index))
    assert not gone, f"cases in the baseline that no longer run: {gone}"
    assert not new, f"cases without a baseline (update it deliberately): {new}"
    assert (got.status == want.status).all()
    bad = []
    for c in METRICS:
        rel = np.abs(got[c] - want[c]) / np.maximum(np.abs(want[c]), 1e-300)
        for cid in rel.index[rel > RTOL]:
            bad.append(f"{cid}: {c} = {got.at[cid, c]:.10g}, baseline {want.at[cid, c]:.10g} (rel {rel[cid]:.1e})")
    assert not bad, "metrics moved (WTFTC_UPDATE_BASELINES=1 to accept):\n" + "\n".join(bad)


def _mean(df, controller, scenario, col):
    sub = df[(df.controller == controller) & (df.scenario == scenario)]
    return float(sub[col].mean())


@pytest.mark.paper
def test_paper_claim3_pi_degrades_at_high_air_content(ci_metrics):
    """Paper Sec. IV claim 3: the PI, tuned for the nominal pitch, degrades badly at 15 %.

    Paper: pitch activity x9.2 and speed error x1.13 (Table I, 10.71/1.17 and
    1.79/1.59). Ours holds in the stronger form: above about 21 m/s the
    unscheduled PI is unstable with the slow faulty actuator (its loop gain
    grows with |dT_a/dbeta| along the trajectory), so both ratios are larger.
    """
    df = ci_metrics
    pitch = _mean(df, "reference", "fault15", "ise_beta_dot") / _mean(df, "reference", "nominal7", "ise_beta_dot")
    speed = _mean(df, "reference", "fault15", "ise_omega_g") / _mean(df, "reference", "nominal7", "ise_omega_g")
    assert pitch > 5.0
    assert speed > 1.1


@pytest.mark.paper
def test_rule_tuned_scheduled_pi_is_worse_than_the_unscheduled_one_at_15_percent(ci_metrics):
    """Not in the paper (issue 14). Both PIs follow the same margins rule at 7 %. Scheduling puts the
    crossover at 5.2 rad/s at every wind, next to the 15 % actuator mode (5.73 rad/s), so at 15 % its
    linearised loop is unstable at every wind (GM -0.5 to -0.6 dB, `wtftc tune`); the unscheduled PI
    reaches that crossover only at 25 m/s. The measured metrics follow the linear prediction.
    (With the benchmark gains the scheduled PI kept 4 rad/s and was the better one at 15 %.)"""
    df = ci_metrics
    assert _mean(df, "reference_scheduled", "fault15", "ise_omega_g") > _mean(df, "reference", "fault15", "ise_omega_g")
    assert _mean(df, "reference_scheduled", "nominal7", "ise_omega_g") < _mean(df, "reference", "nominal7", "ise_omega_g")


def _lpv(df):
    present = set(df.controller)
    if not {"aftc", "pftc"} <= present:
        pytest.fail(f"the LPV controllers did not run: {sorted({'aftc', 'pftc'} - present)}")


@pytest.mark.paper
def test_paper_claim1_holds_at_7_percent_and_fails_at_15(table1_cases):
    """Paper claim 1: AFTC < PFTC < PI on int e^2 at 7 % and 15 % (Table I: 1.00 < 1.18 < 1.59 and
    1.19 < 1.29 < 1.79), on our Table I's own cases (5000 s, its seed).

    What the README reports for this release (the tower mode in the design model, issue 11): it
    holds at 7 % (AFTC 192.0 < PFTC 197.4 < PI 366.3 rad^2/s) and fails at 15 %, where the
    paper-ratio PFTC tracks better than the AFTC (217.2 against 233.8; over five seeds 0.93 +- 0.00
    of the AFTC, docs/pftc.md). Both still beat the PI there. On the rigid design model the claim
    held at both (the PFTC's 15 % row carried the tower oscillation), so a change that flips either
    ordering changes what the docs say.
    """
    df = table1_cases
    _lpv(df)
    a, p, r = (_mean(df, c, "nominal7", "ise_omega_g") for c in ("aftc", "pftc", "reference"))
    assert a < p < r, ("nominal7", a, p, r)
    a, p, r = (_mean(df, c, "fault15", "ise_omega_g") for c in ("aftc", "pftc", "reference"))
    assert p < a < r, ("fault15", a, p, r)


@pytest.mark.paper
def test_paper_claim2_pftc_uses_less_pitch_than_the_aftc_at_7_percent(table1_cases):
    """Paper claim 2 (Table I, 7 %: PFTC 0.94 vs AFTC 1.00 on int beta_dot^2), on Table I's case."""
    df = table1_cases
    _lpv(df)
    assert _mean(df, "pftc", "nominal7", "ise_beta_dot") < _mean(df, "aftc", "nominal7", "ise_beta_dot")
