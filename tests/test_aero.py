"""Aerodynamics (1): the fitted Cp surface, its gradients, Ct, tables, operating point."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wtftc.params import Aerodynamics, Turbine
from wtftc.turbine.aero import (
    SurfaceError,
    aerodynamic_torque,
    cp,
    cp_ct_grad,
    ct,
    load_surface,
    momentum_ct,
    read_cp_ct_cq,
    thrust,
)
from wtftc.turbine.operating_point import operating_point, operating_trajectory, steady_aero_torque

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "cp_table_odgaard2009.csv"
needs_data = pytest.mark.skipif(not DATA.is_file(), reason="../shared/data is absent")

TURBINE = Turbine()
SURF = load_surface(TURBINE.aerodynamics)


def _table():
    with open(DATA) as f:
        head = f.readline()
    lam = np.array(head.split("lambda=")[1].split(";")[0].split(), float)
    beta = np.array(head.split("deg=")[1].split(), float)
    return lam, beta, np.loadtxt(DATA, delimiter=",", comments="#")


@needs_data
def test_cp_fit_error_against_benchmark_table_lambda_4_to_12_beta_0_to_30(record_property):
    lam, beta, table = _table()
    L, B = np.meshgrid(lam, beta, indexing="ij")
    err = cp(L, np.radians(B), SURF) - table
    sel = (L >= 4) & (L <= 12) & (B >= 0) & (B <= 30)
    e_max = float(np.abs(err[sel]).max())
    e_rms = float(np.sqrt(np.mean(err[sel] ** 2)))
    record_property("cp_err_max", e_max)
    record_property("cp_err_rms", e_rms)
    # the table is lambda*Cq with Cq rounded: its own resolution is ~1e-3
    assert e_max < 2e-3, f"max Cp error {e_max:.2e}"
    assert e_rms < 5e-4, f"rms Cp error {e_rms:.2e}"
    # full-load region where the LPV model is linearised
    sel_fl = (L >= 3.5) & (L <= 6) & (B >= 5) & (B <= 30)
    assert np.abs(err[sel_fl]).max() < 1e-3


def test_cp_max_and_optimal_tip_speed_ratio_match_benchmark_0_4554_at_8():
    L, B = np.meshgrid(np.linspace(5, 11, 601), np.radians(np.linspace(-2, 3, 101)), indexing="ij")
    c = cp(L, B, SURF)
    i = np.unravel_index(np.argmax(c), c.shape)
    # benchmark README: Cp_max = 0.4554 at lambda = 8 (on its 0.5-step grid)
    assert abs(c[i] - 0.4554) < 2e-3, c[i]
    assert abs(L[i] - 8.0) < 0.5, L[i]


def test_cp_gradients_match_finite_differences():
    rng = np.random.default_rng(1)
    lam = rng.uniform(3.0, 12.0, 200)
    beta = np.radians(rng.uniform(-1.0, 40.0, 200))
    _, cl, cb, _ = cp_ct_grad(lam, beta, SURF)
    h = 1e-6
    fd_l = (cp(lam + h, beta, SURF) - cp(lam - h, beta, SURF)) / (2 * h)
    fd_b = (cp(lam, beta + h, SURF) - cp(lam, beta - h, SURF)) / (2 * h)
    np.testing.assert_allclose(cl, fd_l, atol=1e-6)
    np.testing.assert_allclose(cb, fd_b, atol=1e-6)


def test_cp_surface_is_smooth_in_full_load_region():
    # second differences of the pitch gradient stay small: no kinks at the 5-deg table points
    beta = np.radians(np.linspace(5, 30, 501))
    for lam in (3.9, 4.5, 5.5):
        g = cp_ct_grad(np.full_like(beta, lam), beta, SURF)[2]
        jump = np.abs(np.diff(g, 2)).max()
        assert jump < 1e-3, (lam, jump)


def test_momentum_ct_inverts_momentum_theory():
    a = np.linspace(-0.2, 0.33, 50)
    c = 4 * a * (1 - a) ** 2
    np.testing.assert_allclose(momentum_ct(c), 4 * a * (1 - a), atol=1e-9)


def test_thrust_coefficient_positive_and_below_one_along_full_load_trajectory():
    tr = operating_trajectory(np.linspace(18, 25, 8), TURBINE, SURF)
    lam = tr["omega_r"] * TURBINE.aerodynamics.radius / tr["v"]
    c = ct(lam, tr["beta"], SURF)
    assert np.all((c > 0.02) & (c < 1.0))
    f = thrust(tr["v"], tr["omega_r"], tr["beta"], TURBINE, SURF)
    assert np.all(np.diff(f) < 0)  # thrust falls as the blades pitch out


def test_operating_point_balances_steady_state_of_drive_train():
    w_r, w_g, t_g, t_a = steady_aero_torque(TURBINE)
    assert t_g == pytest.approx(TURBINE.generator.rated_torque)
    for v in (18.0, 21.5, 25.0):
        op = operating_point(v, TURBINE, SURF)
        ta = aerodynamic_torque(v, op.omega_r, op.beta, TURBINE, SURF)
        assert float(ta) == pytest.approx(t_a, rel=1e-10)
        # high-pitch branch
        assert cp_ct_grad(op.omega_r * TURBINE.aerodynamics.radius / v, op.beta, SURF)[2] < 0
        assert math.degrees(op.beta) > 5.0
        # (2)-(4) right-hand sides vanish
        d = TURBINE.drive_train
        ng, eta = d.gear_ratio, d.efficiency
        rhs2 = op.T_a + d.torsion_damping / ng * op.omega_g - d.torsion_stiffness * op.theta_delta - (
            d.torsion_damping + d.rotor_friction) * op.omega_r
        rhs3 = eta * d.torsion_stiffness / ng * op.theta_delta + eta * d.torsion_damping / ng * op.omega_r - (
            eta * d.torsion_damping / ng**2 + d.generator_friction) * op.omega_g - op.T_g
        assert abs(rhs2) < 1e-6 * op.T_a and abs(rhs3) < 1e-6 * op.T_g


def test_operating_point_partial_derivatives_match_finite_differences():
    op = operating_point(21.5, TURBINE, SURF)

    def ta(v, w, b):
        return float(aerodynamic_torque(v, w, b, TURBINE, SURF))

    h = 1e-5
    fd_w = (ta(op.v, op.omega_r + h, op.beta) - ta(op.v, op.omega_r - h, op.beta)) / (2 * h)
    fd_b = (ta(op.v, op.omega_r, op.beta + h) - ta(op.v, op.omega_r, op.beta - h)) / (2 * h)
    fd_v = (ta(op.v + h, op.omega_r, op.beta) - ta(op.v - h, op.omega_r, op.beta)) / (2 * h)
    assert op.dTa_domega_r == pytest.approx(fd_w, rel=1e-5)
    assert op.dTa_dbeta == pytest.approx(fd_b, rel=1e-5)
    assert op.dTa_dv == pytest.approx(fd_v, rel=1e-5)


def test_operating_point_below_rated_raises_clear_error():
    with pytest.raises(ValueError, match="below rated"):
        operating_point(8.0, TURBINE, SURF)


def _write_table(path: Path, pitch, tsr, cpm, ctm):
    lines = ["# ----- Rotor performance tables -----", "",
             f"# Pitch angle vector, {len(pitch)} entries - x axis (matrix columns) (deg)",
             " ".join(f"{x:.4f}" for x in pitch),
             f"# TSR vector, {len(tsr)} entries - y axis (matrix rows) (-)",
             " ".join(f"{x:.4f}" for x in tsr),
             "# Wind speed vector - z axis (m/s)", "11.4", "", "# Power coefficient", ""]
    lines += [" ".join(f"{x:.8f}" for x in r) for r in cpm]
    lines += ["", "#  Thrust coefficient", ""] + [" ".join(f"{x:.8f}" for x in r) for r in ctm]
    lines += ["", "# Torque coefficient", ""] + [" ".join(f"{x:.8f}" for x in r) for r in cpm / tsr[:, None]]
    path.write_text("\n".join(lines) + "\n")


def test_cp_ct_cq_table_loads_and_reproduces_its_nodes(tmp_path):
    pitch = np.linspace(-5, 30, 15)
    tsr = np.linspace(2, 12, 21)
    T, P = np.meshgrid(tsr, np.radians(pitch), indexing="ij")
    cpm = 0.5 * np.sin(T / 4) * np.cos(P) ** 3
    ctm = 0.8 * np.sin(T / 5) * np.cos(P) ** 2
    f = tmp_path / "Cp_Ct_Cq.txt"
    _write_table(f, pitch, tsr, cpm, ctm)
    p, t, c1, c2, c3 = read_cp_ct_cq(f)
    np.testing.assert_allclose(p, pitch, atol=1e-4)
    np.testing.assert_allclose(c1, cpm, atol=1e-7)
    s = load_surface(Aerodynamics(cp_model=str(f)))
    np.testing.assert_allclose(cp(T, P, s), cpm, atol=1e-6)
    np.testing.assert_allclose(ct(T, P, s), ctm, atol=1e-6)
    assert s.lambda_range == (2.0, 12.0)
    # between nodes: smooth function, close to the analytic one
    tm = 0.5 * (tsr[1:] + tsr[:-1])
    err = np.abs(cp(tm, 0.1, s) - 0.5 * np.sin(tm / 4) * np.cos(0.1) ** 3)
    assert err[2:-2].max() < 1e-4 and err.max() < 1e-3


def test_cp_ct_cq_table_errors_name_the_problem(tmp_path):
    with pytest.raises(SurfaceError, match="not found"):
        load_surface(Aerodynamics(cp_model=str(tmp_path / "nope.txt")))
    f = tmp_path / "bad.txt"
    f.write_text("# Pitch angle vector\n0 1 2 3\n# TSR vector\n1 2 3 4\n# Power coefficient\n1 2 3\n")
    with pytest.raises(SurfaceError, match="missing section|expected 4 TSR rows"):
        read_cp_ct_cq(f)


# --- the kernel's evaluator (issue 17): the power form per knot cell, pinned to the B-spline


def _patch_vs_spline(surf, lam, beta, pat=None):
    """Max |difference| of (Cp, Ct, dCp/dlambda) between cp_ct_patch / cp_dlam_patch and cp_ct_eval."""
    import numba as nb

    from wtftc.turbine.aero import cp_ct_eval, cp_ct_patch, cp_dlam_patch

    @nb.njit
    def diffs(lam, beta, packed, pat, out):
        for k in range(lam.shape[0]):
            c, cl, _, t = cp_ct_eval(lam[k], beta[k], packed)
            c2, t2 = cp_ct_patch(lam[k], beta[k], pat)
            c3, cl3 = cp_dlam_patch(lam[k], beta[k], pat)
            out[0] = max(out[0], abs(c - c2), abs(c - c3))
            out[1] = max(out[1], abs(t - t2))
            out[2] = max(out[2], abs(cl - cl3))

    out = np.zeros(3)
    diffs(lam, beta, surf.packed, surf.patches if pat is None else pat, out)
    return out


def _points(surf, n=200_000, seed=7):
    """Random points over the data range and 0.5 / 0.02 rad beyond it (extrapolation), plus every knot pair."""
    rng = np.random.default_rng(seed)
    (l0, l1), (b0, b1) = surf.lambda_range, surf.beta_range
    ntx, nty = int(surf.packed[1]), int(surf.packed[2])
    tx = surf.packed[8 : 8 + ntx]
    ty = surf.packed[8 + ntx : 8 + ntx + nty]
    kl, kb = np.meshgrid(tx, ty)
    lam = np.concatenate([rng.uniform(l0 - 0.5, l1 + 0.5, n), kl.ravel(), np.nextafter(kl.ravel(), -np.inf)])
    beta = np.concatenate([rng.uniform(b0 - 0.02, b1 + 0.02, n), kb.ravel(), np.nextafter(kb.ravel(), np.inf)])
    return lam, beta


@pytest.mark.parametrize("model", ["wtftc", "package:Cp_Ct_Cq.NREL5MW.txt"])
def test_patch_evaluator_equals_the_bspline_to_rounding(model):
    """The kernel's Cp/Ct (cp_ct_patch) and the wind estimator's Cp, dCp/dlambda (cp_dlam_patch) equal
    cp_ct_eval on both shipped surfaces, inside the data, on every knot (either side) and extrapolated
    beyond it. Measured: <= 2.4e-13 on Cp (values up to 24 where extrapolated), 8.5e-13 on dCp/dlambda."""
    surf = load_surface(Aerodynamics(cp_model=model))
    lam, beta = _points(surf)
    d = _patch_vs_spline(surf, lam, beta)
    assert d[0] < 1e-12 and d[1] < 1e-12 and d[2] < 5e-12, d


def test_patch_pin_fails_on_a_wrong_cell():
    """The pin above can fail: one perturbed coefficient (1e-9 on the u^3 w^3 term of one Cp cell that
    the points cover) is found."""
    from wtftc.turbine.aero import _PHEAD

    surf = SURF
    lam, beta = _points(surf, n=50_000)
    pat = surf.patches.copy()
    ntx, nty, nlx, nly = (int(v) for v in pat[1:5])
    o_c = _PHEAD + ntx + nty + (ntx - 4) + (nty - 4) + nlx + nly
    cell = (10 - 3) * (nty - 7) + (12 - 3)  # lambda span 10, beta span 12: inside the data
    pat[o_c + 32 * cell + 15] += 1e-9
    assert _patch_vs_spline(surf, lam, beta, pat)[0] > 1e-11


def test_patch_span_lookup_matches_the_binary_search():
    """The lookup-table span (_span_fast) is the binary search's (_span) for every point, knots included."""
    import numba as nb

    from wtftc.turbine.aero import _PHEAD, _span, _span_fast

    @nb.njit
    def mismatches(t, pat, o, n, ol, nl, x0, inv, xs):
        bad = 0
        for x in xs:
            if _span(t, n, x) != _span_fast(pat, o, n, ol, nl, x0, inv, x):
                bad += 1
        return bad

    for model in ("wtftc", "package:Cp_Ct_Cq.NREL5MW.txt"):
        surf = load_surface(Aerodynamics(cp_model=model))
        p, pat = surf.packed, surf.patches
        ntx, nty, nlx, nly = (int(v) for v in pat[1:5])
        lam, beta = _points(surf, n=20_000)
        o_lx = _PHEAD + ntx + nty + (ntx - 4) + (nty - 4)
        tx = np.ascontiguousarray(p[8 : 8 + ntx])
        ty = np.ascontiguousarray(p[8 + ntx : 8 + ntx + nty])
        assert mismatches(tx, pat, _PHEAD, ntx - 4, o_lx, nlx, pat[5], pat[6], lam) == 0
        assert mismatches(ty, pat, _PHEAD + ntx, nty - 4, o_lx + nlx, nly, pat[7], pat[8], beta) == 0
