"""The implementability tools of the synthesis (issue 11): pole disk, conditioning re-solve, (19c) support.

Small plants only (the textbook plant of ``test_synthesis_textbook.py`` and a
random affine one), so every SDP solves in well under a second. The shipped
AFTC and PFTC are checked end to end by ``wtftc verify`` (tests/test_lpv_cache_verify.py).
"""

import numpy as np
import pytest

from tests.test_synthesis_textbook import B1, B2, C1, C2, D12, D21, A
from wtftc.lpv.realize import controller_matrices
from wtftc.lpv.synthesis import (
    AffinePlant,
    LyapunovStructure,
    SynthesisSettings,
    SynthesisVariables,
    _support,
    make_variables,
    synthesize,
    theta_squared_coefficient,
    transformed_closed_loop,
)
from wtftc.lpv.verify import closed_loop, hinf_norm

TEXTBOOK = AffinePlant(A, B1, B2, C1, C2, np.zeros((2, 2)), D12, D21)
LTI = LyapunovStructure(X="constant", Y="constant")


def _random_affine_plant(rng, n=4, nw=2, nz=2, nu=1, ny=2):
    def r(*s):
        return rng.standard_normal(s)

    return AffinePlant(
        A0=r(n, n) - 3 * np.eye(n), B1_0=r(n, nw), B2=r(n, nu), C1_0=r(nz, n), C2=r(ny, n),
        D11_0=np.zeros((nz, nw)), D12=r(nz, nu), D21=r(ny, nw),
        A_theta=(r(n, n), r(n, n)), B1_theta=(np.zeros((n, nw)),) * 2, C1_theta=(np.zeros((nz, n)),) * 2,
        D11_theta=(np.zeros((nz, nw)),) * 2, theta_box=((-1.0, 1.0), (-1.0, 1.0)),
        theta_rate=((-0.5, 0.5), (0.0, 0.0)),
    )


def _numeric_variables(rng, plant, y_affine=True):
    n, nu, ny, k = plant.n, plant.nu, plant.ny, plant.n_theta

    def spd():
        M = rng.standard_normal((n, n))
        return M @ M.T + n * np.eye(n)

    def sym():
        M = rng.standard_normal((n, n))
        return 0.1 * (M + M.T)

    zero = np.zeros((n, n))
    return SynthesisVariables(
        spd(), (zero,) * k, spd(), tuple(sym() for _ in range(k)) if y_affine else (zero,) * k,
        rng.standard_normal((n, n)), tuple(rng.standard_normal((n, n)) for _ in range(k)),
        rng.standard_normal((n, ny)), tuple(rng.standard_normal((n, ny)) for _ in range(k)),
        rng.standard_normal((nu, n)), tuple(rng.standard_normal((nu, n)) for _ in range(k)),
        rng.standard_normal((nu, ny)), tuple(rng.standard_normal((nu, ny)) for _ in range(k)),
    )


def _values(V):
    return {
        k + "0": np.asarray(getattr(V, k + "0"), float) for k in ("X", "Y", "Ah", "Bh", "Ch", "Dh")
    } | {k: np.array([np.asarray(c, float) for c in getattr(V, k)]) for k in ("X", "Y", "Ah", "Bh", "Ch", "Dh")}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_transformed_closed_loop_has_the_eigenvalues_of_the_loop_rebuilt_by_24(seed):
    """eig(P^-1 A_) = eig(A_cl) with the controller of (24): the identity the pole disk rests on."""
    rng = np.random.default_rng(seed)
    plant = _random_affine_plant(rng)
    V = _numeric_variables(rng, plant)
    th = tuple(rng.uniform(-1, 1, plant.n_theta))
    (a11, a12, a21, a22), mats = transformed_closed_loop(plant, V, th, ())
    X, Y = mats[8], mats[9]
    n = plant.n
    P = np.block([[X, np.eye(n)], [np.eye(n), Y]])
    A_ = np.block([[a11, a12], [a21, a22]])
    ev_lmi = np.sort_complex(np.linalg.eigvals(np.linalg.solve(P, A_)))
    Ap, _, B2p, _, C2p, *_ = plant.matrices(th)
    K = controller_matrices(_values(V), Ap, B2p, C2p, th)
    ev_loop = np.sort_complex(np.linalg.eigvals(closed_loop(plant.matrices(th), K)[0]))
    assert np.allclose(ev_lmi, ev_loop, rtol=1e-7, atol=1e-7 * np.abs(ev_loop).max())


def test_pole_disk_puts_every_closed_loop_pole_inside_the_disk():
    """Unconstrained, the textbook loop has a pole at |s| = 2.04; with r = 1.5 every pole is inside."""

    def fastest(res):
        K = controller_matrices(res.values, A, B2, C2, ())
        return np.abs(np.linalg.eigvals(closed_loop(TEXTBOOK.matrices(()), K)[0])).max()

    free = synthesize(TEXTBOOK, LTI, SynthesisSettings(margin=1e-9, conditioning_resolve=False))
    # the shipped margin m = 1e-6: the solver's feasibility tolerance (1e-8 per residual entry, scaled)
    # can honour it; at m = 1e-9 the returned point violates the disk by 3.7e-7 > m, which
    # SolveInfo.feasible reports, and its controller has a pole at |s| = 2.8 (below)
    disk = synthesize(TEXTBOOK, LTI, SynthesisSettings(margin=1e-6, conditioning_resolve=False, pole_radius_rad_s=1.5))
    assert free.status == disk.status == "optimal"
    assert fastest(free) > 2.0  # the constraint binds
    assert fastest(disk) < 1.5
    tiny = synthesize(TEXTBOOK, LTI, SynthesisSettings(margin=1e-9, conditioning_resolve=False, pole_radius_rad_s=1.5))
    if fastest(tiny) >= 1.5:  # a disk that did not hold must not pass as a feasible point
        assert not tiny.solves[0].feasible
    assert disk.gamma > free.gamma  # and costs performance here (the open loop has |s| = 2 poles)


def test_recondition_fixes_the_backed_off_gamma_and_conditions_I_minus_XY():
    base = synthesize(TEXTBOOK, LTI, SynthesisSettings(margin=1e-9, conditioning_resolve=False))
    res = synthesize(TEXTBOOK, LTI, SynthesisSettings(margin=1e-9, conditioning_resolve=True, conditioning_slack=0.03))
    assert res.status == "optimal" and res.conditioning_used
    assert res.gamma_opt == pytest.approx(base.gamma, rel=1e-6)
    assert res.gamma == pytest.approx(1.03 * res.gamma_opt, rel=1e-12)
    assert res.cond_IXY < 1e-4 * base.cond_IXY  # measured 1.2e8 -> 77
    assert res.conditioning_t > 1.0
    # the returned matrices certify the backed-off gamma (independent H-infinity norm of the rebuilt loop)
    K = controller_matrices(res.values, A, B2, C2, ())
    _lo, hi = hinf_norm(*closed_loop(TEXTBOOK.matrices(()), K))
    assert hi <= res.gamma


def test_theta_squared_coefficient_lives_on_the_phi22_rows_with_X_constant():
    """(19c) with X constant and B1, C1 constant: F_ii is non-zero only on the Y rows (n..2n-1)."""
    rng = np.random.default_rng(3)
    plant = _random_affine_plant(rng)
    V = make_variables(plant, LyapunovStructure(X="constant", Y="affine"))
    for i in range(plant.n_theta):
        Fii = theta_squared_coefficient(plant, V, i, ())
        S = _support(0.5 * (Fii + Fii.T), scale=(theta_squared_coefficient(plant, V, i, ()),))
        assert list(S) == list(range(plant.n, 2 * plant.n))


def _fastest(res):
    K = controller_matrices(res.values, A, B2, C2, ())
    return np.abs(np.linalg.eigvals(closed_loop(TEXTBOOK.matrices(()), K)[0])).max()


def test_final_pole_region_is_imposed_by_the_returned_solve_only():
    """pole_region_solves: final. The gamma solve runs without the disk (so its optimum is the
    disk-free one, a lower bound of the disk's), the conditioning re-solve imposes it and is taken,
    and the returned loop has every pole in the disk."""
    common = dict(margin=1e-6, conditioning_resolve=True, conditioning_slack=0.3, pole_radius_rad_s=2.0)
    free = synthesize(TEXTBOOK, LTI, SynthesisSettings(margin=1e-6, conditioning_resolve=False))
    every = synthesize(TEXTBOOK, LTI, SynthesisSettings(**common))
    final = synthesize(TEXTBOOK, LTI, SynthesisSettings(**common, pole_region_solves="final"))
    assert [s.pole_region for s in every.solves] == [True, True]
    assert [s.pole_region for s in final.solves] == [False, True]
    assert final.status == "optimal" and final.conditioning_used
    assert final.gamma_opt == pytest.approx(free.gamma, rel=1e-5)
    assert final.gamma_opt < every.gamma_opt  # the disk binds (free: 1.147, with the disk 1.184)
    assert final.gamma == pytest.approx(1.3 * final.gamma_opt, rel=1e-12)
    assert _fastest(free) > 2.0 and _fastest(final) < 2.0
    K = controller_matrices(final.values, A, B2, C2, ())
    _lo, hi = hinf_norm(*closed_loop(TEXTBOOK.matrices(()), K))
    assert hi <= final.gamma


def test_final_pole_region_falls_back_to_every_solve_when_the_disk_solve_fails():
    """A disk that costs more than the back-off (r = 1.5: gamma 21.1 against 1.147 free; back-off
    0.01 %): the disk's re-solve at 1.0001*gamma_free is infeasible, so the synthesis is repeated with the disk in every solve and
    returns that design (all four solves on record)."""
    common = dict(margin=1e-6, conditioning_resolve=True, conditioning_slack=1e-4, pole_radius_rad_s=1.5)
    every = synthesize(TEXTBOOK, LTI, SynthesisSettings(**common))
    final = synthesize(TEXTBOOK, LTI, SynthesisSettings(**common, pole_region_solves="final"))
    assert [s.pole_region for s in final.solves] == [False, True, True, True]
    assert final.solves[1].status.startswith("infeasible")
    assert final.settings.pole_region_solves == "final"
    assert final.gamma_opt == every.gamma_opt and final.gamma == every.gamma
    assert _fastest(final) < 1.5
