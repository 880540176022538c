"""verify's (19a)/(19c) builders against the synthesis twin, and the loop-state split (issue 11).

No synthesis here: random plants and random values of the unknowns (seeded), the
synthesis :func:`wtftc.lpv.synthesis.lmi_19a` evaluated on numpy-valued
:class:`SynthesisVariables`, and the real Fig. 4 plant built from the shipped config.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from wtftc.lpv.synthesis import AffinePlant, SynthesisVariables, lmi_19a
from wtftc.lpv.verify import _lmi19a_numpy, _loop_closed_loop, closed_loop, lmi_19c, loop_states

N_X, N_W, N_Z, N_U, N_Y, K = 4, 2, 2, 1, 2, 2  # states, w, z, u, y, measured parameters


def random_plant(rng) -> AffinePlant:
    def r(*shape):
        return rng.standard_normal(shape)

    return AffinePlant(
        A0=r(N_X, N_X), B1_0=r(N_X, N_W), B2=r(N_X, N_U), C1_0=r(N_Z, N_X), C2=r(N_Y, N_X),
        D11_0=r(N_Z, N_W), D12=r(N_Z, N_U), D21=r(N_Y, N_W),
        A_theta=tuple(r(N_X, N_X) for _ in range(K)), B1_theta=tuple(r(N_X, N_W) for _ in range(K)),
        C1_theta=tuple(r(N_Z, N_X) for _ in range(K)), D11_theta=tuple(r(N_Z, N_W) for _ in range(K)),
        A_delta=(r(N_X, N_X),), theta_box=((-1.0, 1.0),) * K, theta_rate=((-0.7, 0.7), (-0.3, 0.3)),
        delta_box=((-1.0, 1.0),),
    )


def random_solution(rng) -> dict[str, np.ndarray]:
    """Both X and Y affine (so X_dot and Y_dot are both nonzero), symmetric Lyapunov coefficients."""

    def sym(*lead):
        M = rng.standard_normal((*lead, N_X, N_X))
        return 0.5 * (M + np.swapaxes(M, -1, -2))

    shapes = {"Ah": (N_X, N_X), "Bh": (N_X, N_Y), "Ch": (N_U, N_X), "Dh": (N_U, N_Y)}
    sol = {"X0": sym(), "X": sym(K), "Y0": sym(), "Y": sym(K)}
    for key, shape in shapes.items():
        sol[key + "0"] = rng.standard_normal(shape)
        sol[key] = rng.standard_normal((K, *shape))
    return sol


def as_variables(sol) -> SynthesisVariables:
    """The synthesis' variables container holding numbers instead of cvxpy variables."""
    args = []
    for key in ("X", "Y", "Ah", "Bh", "Ch", "Dh"):
        args += [sol[key + "0"], tuple(sol[key])]
    return SynthesisVariables(*args)


def synthesis_19a(plant, sol, theta, theta_dot, delta, gamma) -> np.ndarray:
    F = lmi_19a(plant, as_variables(sol), theta, theta_dot, delta, gamma).value
    return 0.5 * (F + F.T)


def verify_19a(plant, sol, theta, theta_dot, delta, gamma) -> np.ndarray:
    A_lin = sum(d * Aj for d, Aj in zip(delta, plant.A_delta, strict=True))
    return _lmi19a_numpy(plant.matrices(theta, delta), sol, theta, theta_dot, gamma, A_lin)


@pytest.mark.parametrize("seed", range(5))
def test_verify_19a_equals_the_synthesis_19a_at_random_values(seed):
    rng = np.random.default_rng(seed)
    plant, sol = random_plant(rng), random_solution(rng)
    theta, theta_dot = rng.uniform(-1, 1, K), rng.uniform(-0.7, 0.7, K)
    delta, gamma = rng.uniform(-1, 1, 1), float(rng.uniform(0.5, 2.0))
    Fs = synthesis_19a(plant, sol, theta, theta_dot, delta, gamma)
    Fv = verify_19a(plant, sol, theta, theta_dot, delta, gamma)
    assert np.abs(Fv - Fs).max() <= 1e-13 * np.abs(Fs).max()  # equal to rounding, incl. the PFTC Delta term
    # the Delta term and the rate terms are really exercised
    assert np.abs(Fs - synthesis_19a(plant, sol, theta, theta_dot, (0.0,), gamma)).max() > 1e-2
    assert np.abs(Fs - synthesis_19a(plant, sol, theta, 0 * theta_dot, delta, gamma)).max() > 1e-2


def test_doubled_rate_terms_differ_from_the_synthesis_twin():
    """The old verify bug (X_dot, Y_dot inside the (*), so counted twice) is what the twin test catches."""
    rng = np.random.default_rng(11)
    plant, sol = random_plant(rng), random_solution(rng)
    theta, theta_dot, delta = rng.uniform(-1, 1, K), rng.uniform(-0.7, 0.7, K), (0.3,)
    Fs = synthesis_19a(plant, sol, theta, theta_dot, delta, 1.0)
    # (19a) is linear in theta_dot: doubling theta_dot is exactly 2*X_dot and -2*Y_dot
    F_doubled = verify_19a(plant, sol, theta, 2 * theta_dot, delta, 1.0)
    assert np.abs(F_doubled - Fs).max() > 1e-2 * np.abs(Fs).max()
    assert np.abs(verify_19a(plant, sol, theta, theta_dot, delta, 1.0) - Fs).max() <= 1e-13 * np.abs(Fs).max()


@pytest.mark.parametrize("passive", [False, True])
def test_hand_written_19c_is_the_theta_squared_coefficient_of_19a(passive):
    """lmi_19c (used by the tightness re-solve) equals (F(e_i) + F(-e_i))/2 - F(0) of the numpy (19a)."""
    rng = np.random.default_rng(3)
    plant, sol = random_plant(rng), random_solution(rng)
    delta = (0.8,) if passive else (0.0,)
    A_lin = plant.A_delta[0] * delta[0]
    zero = np.zeros(K)
    for i in range(K):
        e = np.zeros(K)
        e[i] = 1.0
        F2 = 0.5 * (verify_19a(plant, sol, e, zero, delta, 0.0) + verify_19a(plant, sol, -e, zero, delta, 0.0)) \
            - verify_19a(plant, sol, zero, zero, delta, 0.0)
        Fii = lmi_19c(sol["X"][i], sol["Y"][i], plant.A_theta[i], plant.B1_theta[i], plant.C1_theta[i], N_W, N_Z,
                      A_lin if passive else None)
        Fii = 0.5 * (Fii + Fii.T)
        assert np.abs(Fii - F2).max() <= 1e-12 * np.abs(F2).max()
        if passive:  # the Y_i*(A^Delta)'*X_i block matters: leaving it out is detected
            Fno = lmi_19c(sol["X"][i], sol["Y"][i], plant.A_theta[i], plant.B1_theta[i], plant.C1_theta[i],
                          N_W, N_Z, None)
            assert np.abs(0.5 * (Fno + Fno.T) - F2).max() > 1e-2


@pytest.fixture(scope="module")
def fig4_plant():
    from wtftc.config import default_turbine, load_controller
    from wtftc.lpv.design import model_from_config
    from wtftc.turbine.aero import load_surface

    tb = default_turbine()
    return model_from_config(load_controller("aftc"), tb, load_surface(tb.aerodynamics)).plant


def test_loop_states_of_the_fig4_plant_leave_out_the_weight_states(fig4_plant):
    from wtftc.lpv.model import STATE_NAMES, TOWER_STATE_NAMES

    mask = loop_states(fig4_plant)
    names = STATE_NAMES + TOWER_STATE_NAMES  # the shipped design model carries the tower mode (model.tower)
    # the tower states are in the loop: the pitch moves the thrust, and x_t' reaches omega_r
    assert [n for n, m in zip(names, mask, strict=True) if not m] == ["x_D", "x_S", "x_M"]


def _spectrum_split_error(plant, mask, rng) -> float:
    """max distance between eig(A_cl) and eig(loop A_cl) u eig(A outside the loop), any controller."""
    worst = 0.0
    for th in itertools.product((-1.0, 1.0), repeat=plant.n_theta):
        P = plant.matrices(th)
        n = plant.n
        K_ = (rng.standard_normal((n, n)) - 3 * np.eye(n), rng.standard_normal((n, plant.ny)),
              rng.standard_normal((plant.nu, n)), rng.standard_normal((plant.nu, plant.ny)))
        full = np.sort_complex(np.linalg.eigvals(closed_loop(P, K_)[0]))
        parts = np.concatenate([np.linalg.eigvals(_loop_closed_loop(P, K_, mask)),
                                np.linalg.eigvals(P[0][np.ix_(~mask, ~mask)])])
        parts = np.sort_complex(parts)
        scale = np.abs(full).max()
        # match each eigenvalue to its nearest partner (sorting complex numbers pairs them only roughly)
        d = np.abs(full[:, None] - parts[None, :]).min(axis=1).max()
        worst = max(worst, float(d / scale))
    return worst


def test_closed_loop_spectrum_is_the_loop_modes_plus_the_weight_modes(fig4_plant):
    rng = np.random.default_rng(5)
    mask = loop_states(fig4_plant)
    assert _spectrum_split_error(fig4_plant, mask, rng) < 1e-8
    wrong = mask.copy()
    wrong[1] = False  # omega_g is in the loop: calling it a weight state breaks the split
    assert _spectrum_split_error(fig4_plant, wrong, rng) > 1e-3
