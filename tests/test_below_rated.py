"""Below-rated shares of the Table I metrics (issue 14, wtftc/below_rated.py)."""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest
from _simhelp import SURF, TURBINE

from wtftc.below_rated import case_share, rated_wind, share_table
from wtftc.turbine.operating_point import operating_point


def test_rated_wind_is_the_lowest_wind_with_a_full_load_point():
    v = rated_wind(TURBINE, SURF)
    assert operating_point(v + 1e-6, TURBINE, SURF).beta >= TURBINE.pitch.min_angle
    with pytest.raises(ValueError, match="below rated"):  # Cp_max at rated speed no longer suffices
        operating_point(v - 1e-3, TURBINE, SURF)
    assert 12.0 < v < 12.5  # [m/s] sloth2010 (docs/simulator.md: 12.29)


def _case(path, ctrl, *, below_fraction, e_below, e_above, seed=0):
    n = 1000
    t = np.arange(n) * 0.1
    nb = int(below_fraction * n)
    v = np.where(np.arange(n) < nb, 10.0, 20.0)
    wg = 162.0 + np.where(np.arange(n) < nb, e_below, e_above)
    beta = np.tile(np.radians(np.where(np.arange(n) < nb, -2.0, 5.0 + np.sin(t)))[:, None], (1, 3))
    with h5py.File(path, "w") as f:
        for k, a in (("t", t), ("omega_g", wg), ("beta", beta), ("v_eff", v)):
            f[k] = a
        f.attrs.update({"case_id": path.stem, "scenario": "nominal7", "controller": ctrl, "seed_index": seed,
                        "ise_omega_g": float(((wg - 162.0) ** 2).sum() * 0.1), "ise_beta_dot": 1.0})


def test_shares_of_a_known_series(tmp_path):
    (tmp_path / "cases").mkdir()
    p = tmp_path / "cases" / "nominal7__pi__s000.h5"
    _case(p, "pi", below_fraction=0.04, e_below=-10.0, e_above=1.0)
    s = case_share(p, 12.29, 162.0, TURBINE.pitch.min_angle)
    assert s.time_share == pytest.approx(0.04)
    # int e^2: 40 samples of 100 against 960 of 1 -> 4000/4960
    assert s.e2_share == pytest.approx(4000.0 / 4960.0)
    assert s.pmin_time_share == pytest.approx(0.04)
    assert s.e2_full_load == pytest.approx(960.0 * 0.1)
    assert s.e2_series_vs_kernel == pytest.approx(1.0)
    rows = share_table(tmp_path, TURBINE, SURF, ("pi", "nominal7"))
    assert rows[0]["e2_full_load_ratio"] == pytest.approx(1.0) and math.isclose(rows[0]["e2_below_pct"],
                                                                                 100 * 4000 / 4960)


def test_the_stored_rated_wind_is_the_bisected_one_and_is_read_back(tmp_path, monkeypatch):
    """issue 17: ``wtftc table`` keeps the rated wind (``cache_dir``) instead of bisecting in every call; the
    bisection stops at adjacent floats, which is where the 60 halvings it ran before ended too."""
    import json

    import wtftc.turbine.operating_point as op

    def full_load(v):
        try:
            return operating_point(v, TURBINE, SURF).beta >= TURBINE.pitch.min_angle
        except ValueError:
            return False

    lo, hi = 5.0, 25.0
    for _ in range(60):  # the bisection before the stop: all 60 halvings
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if full_load(mid) else (mid, hi)
    v = rated_wind(TURBINE, SURF)
    assert v == hi and np.nextafter(v, 0.0) == lo  # the same float, its bracket adjacent
    assert rated_wind(TURBINE, SURF, cache_dir=tmp_path) == v  # computed and stored
    (rec,) = tmp_path.glob("rated-wind-*.json")

    def no_operating_point(*a, **k):
        raise AssertionError("bisected again although the rated wind is stored")

    monkeypatch.setattr(op, "operating_point", no_operating_point)
    assert rated_wind(TURBINE, SURF, cache_dir=tmp_path) == v  # read back, bit for bit
    monkeypatch.undo()
    rec.write_text(json.dumps({"format": 1, "key": "another", "value": 11.0}))  # a foreign record
    assert rated_wind(TURBINE, SURF, cache_dir=tmp_path) == v
    assert json.loads(rec.read_text())["value"] == v  # recomputed and rewritten
