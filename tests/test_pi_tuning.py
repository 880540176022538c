"""The reference PI's tuning rule (issue 14): margins by two independent ways, and the rule's choice.

Oracle: python-control (``stability_margins`` and ``feedback`` poles on the
state-space plant with a 6th-order Pade delay), against our exact-delay
frequency sweep (:func:`wtftc.control.pi_tuning.loop_margins`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _simhelp import RESULTS_ROOT

from wtftc.config import PITuning, ReferenceControllerConfig, load_controller, load_turbine
from wtftc.control.pi_tuning import loop_margins, pi_gains, plant_loop, tune_reference_pi
from wtftc.turbine.aero import load_surface

control = pytest.importorskip("control")

TURBINE = load_turbine("sloth2010")
SURFACE = load_surface(TURBINE.aerodynamics)
REF = pi_gains(load_controller("reference"), TURBINE, SURFACE)


def _control_margins(loop, kp: float, ki: float):
    """python-control: (GM [dB], PM [deg], closed-loop stable) of L = -C*P."""
    P = control.ss(loop.A, loop.b.reshape(-1, 1), loop.c.reshape(1, -1), 0.0)
    num, den = control.pade(loop.delay, 6)
    D = control.tf(num, den)
    C = control.tf([math.radians(kp), math.radians(ki)], [1.0, 0.0])
    L = -(control.tf2ss(C) * P * control.tf2ss(D))  # state space throughout (ss2tf is ill-conditioned here)
    gm, pm, _, _, _, _ = control.stability_margins(L)
    cl = control.feedback(L, 1)
    stable = bool(np.all(np.real(control.poles(cl)) < 0))
    return 20 * math.log10(gm), pm, stable


@pytest.mark.parametrize(("air", "v"), [(7.0, 18.0), (7.0, 21.5), (7.0, 25.0), (15.0, 18.0)])
def test_margins_agree_with_python_control(air, v):
    loop = plant_loop(TURBINE, SURFACE, v, air)
    ours = loop_margins(loop, REF.kp, REF.ki)
    gm, pm, stable = _control_margins(loop, REF.kp, REF.ki)
    # tolerances: the 6th-order Pade vs the exact delay differ by < 1e-6 rad at 10 rad/s;
    # printed to 0.01 dB and 0.1 deg
    assert ours.gain_margin_db == pytest.approx(gm, abs=0.01)
    assert ours.phase_margin_deg == pytest.approx(pm, abs=0.1)
    assert ours.stable == stable


def test_stability_flag_agrees_with_python_control_on_an_unstable_loop():
    loop = plant_loop(TURBINE, SURFACE, 25.0, 15.0)  # the benchmark gains at 15 %, 25 m/s: unstable
    ours = loop_margins(loop, 4.0, 1.0)
    gm, _, stable = _control_margins(loop, 4.0, 1.0)
    assert not stable and not ours.stable
    assert ours.gain_margin_db == pytest.approx(gm, abs=0.01) and gm < 0


def test_rule_gains_meet_targets_and_one_percent_more_violates():
    tu = load_controller("reference").tuning
    assert REF.ki == pytest.approx(tu.ki_over_kp * REF.kp, rel=1e-12)
    winds = np.arange(tu.wind_range_m_s[0], tu.wind_range_m_s[1] + 1e-9, tu.wind_step_m_s)
    ms = [loop_margins(plant_loop(TURBINE, SURFACE, v, tu.air_content_pct), REF.kp, REF.ki) for v in winds]
    assert all(m.meets(tu.gain_margin_db, tu.phase_margin_deg) for m in ms)
    k = 1.01 * REF.kp
    more = [loop_margins(plant_loop(TURBINE, SURFACE, v, tu.air_content_pct), k, tu.ki_over_kp * k) for v in winds]
    assert not all(m.meets(tu.gain_margin_db, tu.phase_margin_deg) for m in more)


def test_tighter_targets_give_smaller_gains():
    base = load_controller("reference").tuning
    tight = tune_reference_pi(base.model_copy(update={"gain_margin_db": 8.0}), TURBINE, SURFACE)
    assert tight.kp < REF.kp
    assert tight.worst.gain_margin_db == pytest.approx(8.0, abs=1e-6) or tight.worst.phase_margin_deg == pytest.approx(
        base.phase_margin_deg, abs=1e-6)


def test_scheduled_variant_follows_the_rule_at_every_wind():
    res = pi_gains(load_controller("reference_scheduled"), TURBINE, SURFACE)
    seven = [m for m in res.table if m.air_content_pct == 7.0]
    assert all(m.gain_margin_db >= 6.0 - 1e-6 and m.phase_margin_deg >= 45.0 for m in seven)
    assert res.worst.gain_margin_db == pytest.approx(6.0, abs=1e-6)  # the rule binds somewhere


def test_benchmark_pi_keeps_the_benchmark_gains():
    res = pi_gains(load_controller("benchmark_pi"), TURBINE, SURFACE)
    assert (res.kp, res.ki) == (4.0, 1.0)
    assert res.rule.startswith("fixed")


def test_margins_rule_rejects_explicit_gains():
    with pytest.raises(ValueError, match="tuning.rule 'margins', which computes the gains"):
        ReferenceControllerConfig(kp=3.0, tuning=PITuning(rule="margins"))


def test_tuned_gains_are_recorded_in_the_spec():
    from wtftc.params import Scenario
    from wtftc.sim.factory import build_controller

    spec = build_controller(load_controller("reference"), TURBINE, Scenario(), root=RESULTS_ROOT)
    assert spec.info["kp"] == pytest.approx(REF.kp) and spec.params[0] == pytest.approx(REF.kp)
    assert spec.info["tuning_rule"].startswith("margins")
    assert len(spec.info["margins"]) == 6


def test_tune_cli_prints_gains_and_margins():
    from typer.testing import CliRunner

    from wtftc.cli import app

    res = CliRunner().invoke(app, ["tune", "--controller", "reference"])
    assert res.exit_code == 0, res.output
    assert f"Kp = {REF.kp:.4f}" in res.stdout and "GM [dB]" in res.stdout
    bad = CliRunner().invoke(app, ["tune", "--controller", "aftc"])
    assert bad.exit_code == 2 and "not a PI controller" in bad.stderr



# --------------------------------------------------------------------------- stored tunings (issue 17)


def _as_json(res) -> str:
    import dataclasses
    import json

    return json.dumps(dataclasses.asdict(res), sort_keys=True)  # NaN/inf spelled out: comparable


@pytest.fixture
def fresh(monkeypatch):
    """An empty per-process cache and a spy on the tuning itself (counts the calls, returns REF)."""
    import wtftc.control.pi_tuning as pt

    monkeypatch.setattr(pt, "_CACHE", {})
    calls = []

    def spy(cfg, turbine, surface):
        calls.append(turbine)
        return REF

    return pt, calls, spy


def test_stored_tuning_reads_back_bit_identical(tmp_path, fresh, monkeypatch):
    pt, calls, spy = fresh
    cfg = load_controller("reference")
    first = pt.pi_gains(cfg, TURBINE, SURFACE, cache_dir=tmp_path)  # tunes (the real rule) and stores
    assert _as_json(first) == _as_json(REF)
    (stored,) = tmp_path.glob("*.json")
    assert stored.stem == pt.tuning_key(cfg, TURBINE, SURFACE)
    monkeypatch.setattr(pt, "_CACHE", {})
    monkeypatch.setattr(pt, "_pi_gains", lambda *a: pytest.fail("re-tuned although the tuning is stored"))
    again = pt.pi_gains(cfg, TURBINE, SURFACE, cache_dir=tmp_path)
    assert _as_json(again) == _as_json(REF) and again.kp == REF.kp and again.ki == REF.ki


def test_changed_turbine_config_surface_or_code_re_tunes(tmp_path, fresh, monkeypatch):
    pt, calls, spy = fresh
    monkeypatch.setattr(pt, "_pi_gains", spy)
    cfg = load_controller("reference")
    pt.pi_gains(cfg, TURBINE, SURFACE, cache_dir=tmp_path)
    assert len(calls) == 1
    monkeypatch.setattr(pt, "_CACHE", {})
    pt.pi_gains(cfg, TURBINE, SURFACE, cache_dir=tmp_path)  # stored: no new tuning
    assert len(calls) == 1
    slower = TURBINE.model_copy(update={"pitch": TURBINE.pitch.model_copy(update={"delay": 2 * TURBINE.pitch.delay})})
    pt.pi_gains(cfg, slower, SURFACE, cache_dir=tmp_path)
    assert len(calls) == 2 and calls[-1] is slower
    tighter = cfg.model_copy(update={"tuning": cfg.tuning.model_copy(update={"gain_margin_db": 7.0})})
    pt.pi_gains(tighter, TURBINE, SURFACE, cache_dir=tmp_path)
    assert len(calls) == 3
    other = type(SURFACE)(packed=SURFACE.packed * (1 + 1e-12), lambda_range=SURFACE.lambda_range,
                          beta_range=SURFACE.beta_range, name=SURFACE.name)
    pt.pi_gains(cfg, TURBINE, other, cache_dir=tmp_path)
    assert len(calls) == 4
    monkeypatch.setattr(pt, "_CACHE", {})
    monkeypatch.setattr(pt, "_code_digest", lambda: "edited pi_tuning.py")
    pt.pi_gains(cfg, TURBINE, SURFACE, cache_dir=tmp_path)
    assert len(calls) == 5
    assert len(list(tmp_path.glob("*.json"))) == 5


def test_unreadable_stored_tuning_is_recomputed(tmp_path, fresh, monkeypatch):
    pt, calls, spy = fresh
    monkeypatch.setattr(pt, "_pi_gains", spy)
    cfg = load_controller("reference")
    path = tmp_path / f"{pt.tuning_key(cfg, TURBINE, SURFACE)}.json"
    path.write_text('{"format": 1, "key": "truncated')
    res = pt.pi_gains(cfg, TURBINE, SURFACE, cache_dir=tmp_path)
    assert len(calls) == 1 and _as_json(res) == _as_json(REF)
    assert _as_json(pt._read_cached(tmp_path, path.stem)) == _as_json(REF)  # rewritten
