"""Controller realisation from the LMI solution: (22)-(24), and discretisation.

At a parameter value theta (normalised), from X(theta), Y(theta) and the
change of variables A^, B^, C^, D^(theta) of (17)-(18), the factorisation (22)

    I - X*Y = N*M'

is chosen so that theta_dot drops out of (23a):

- X constant (default): N = I, M' = I - X*Y(theta). Then
  X*Y_dot + N*M'_dot = X*Y_dot - X*Y_dot = 0 and (23a) becomes (24);
- Y constant, X affine: M = I, N = I - X(theta)*Y, and likewise;
- both affine: N = I, M' = I - X*Y, and (23a) keeps -X_dot*Y; the caller must
  pass theta_dot (:func:`controller_matrices` raises without it).

Then (23b)-(24)::

    D_c = D^                                                         (23d)
    C_c = (C^ - D_c*C2*Y)*M^-T                                        (23c)
    B_c = N^-1*(B^ - X*B2*D_c)                                        (23b)
    A_c = N^-1*(A^ - B^*C2*Y - X*(A(theta) - B2*D_c*C2)*Y - X*B2*C^)*M^-T   (24)

A(theta) is the measured part only (Delta = 0 for the PFTC).

References
----------
.. [1] C. Sloth, T. Esbensen, J. Stoustrup, ACC 2010, (22)-(24).
.. [2] P. Apkarian, R. J. Adams, IEEE TCST 6(1), 1998, Table I.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wtftc.discretize import zoh

__all__ = ["controller_matrices", "discretize", "evaluate_affine"]


def evaluate_affine(c0: np.ndarray, cs: np.ndarray, theta: Sequence[float]) -> np.ndarray:
    """c0 + sum_i theta_i*cs[i]."""
    out = np.array(c0, dtype=float, copy=True)
    for t, c in zip(theta, cs, strict=False):
        out += t * c
    return out


def controller_matrices(
    values: dict[str, np.ndarray],
    A: np.ndarray,
    B2: np.ndarray,
    C2: np.ndarray,
    theta: Sequence[float],
    *,
    theta_dot: Sequence[float] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Continuous-time controller (A_c, B_c, C_c, D_c) at theta by (22)-(24).

    Parameters
    ----------
    values : dict
        The LMI solution: ``X0, X, Y0, Y, Ah0, Ah, Bh0, Bh, Ch0, Ch, Dh0, Dh``
        (coefficient arrays stacked on axis 0, normalised parameters).
    A, B2, C2 : numpy.ndarray
        Plant matrices at theta (measured part; Delta = 0).
    theta : sequence of float
        Normalised measured parameters.
    theta_dot : sequence of float, optional
        Needed only when both X and Y are affine.
    """
    n = A.shape[0]
    eye = np.eye(n)
    x_aff = bool(np.any(values["X"])) if values["X"].size else False
    y_aff = bool(np.any(values["Y"])) if values["Y"].size else False
    X = evaluate_affine(values["X0"], values["X"], theta)
    Y = evaluate_affine(values["Y0"], values["Y"], theta)
    Ah = evaluate_affine(values["Ah0"], values["Ah"], theta)
    Bh = evaluate_affine(values["Bh0"], values["Bh"], theta)
    Ch = evaluate_affine(values["Ch0"], values["Ch"], theta)
    Dh = evaluate_affine(values["Dh0"], values["Dh"], theta)
    extra = np.zeros((n, n))
    if x_aff and y_aff:
        if theta_dot is None:
            raise ValueError("X and Y both affine: the controller needs theta_dot (23a)")
        Xd = evaluate_affine(np.zeros((n, n)), values["X"], theta_dot)
        extra = -Xd @ Y  # X*Y_dot + N*M'_dot with N = I, M' = I - X*Y
    if x_aff and not y_aff:
        N = eye - X @ Y  # (22) with M = I
        Mt = eye
    else:
        N = eye  # (22) with N = I
        Mt = eye - X @ Y
    Dc = Dh  # (23d)
    Mt_inv = np.linalg.inv(Mt)  # M^-T (Mt = M')
    Cc = (Ch - Dc @ C2 @ Y) @ Mt_inv  # (23c)
    Bc = np.linalg.solve(N, Bh - X @ B2 @ Dc)  # (23b)
    inner = extra + Ah - Bh @ C2 @ Y - X @ (A - B2 @ Dc @ C2) @ Y - X @ B2 @ Ch
    Ac = np.linalg.solve(N, inner) @ Mt_inv  # (24)
    return Ac, Bc, Cc, Dc


def discretize(
    Ac: np.ndarray, Bc: np.ndarray, Cc: np.ndarray, Dc: np.ndarray, h: float, method: str = "tustin"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Discrete controller x[k+1] = Ad x[k] + Bd y[k], u[k] = Cd x[k] + Dd y[k] with step h [s].

    ``tustin`` (bilinear, default: preserves stability and the H-infinity norm
    up to frequency warping) or ``zoh`` (exact for a held input).
    """
    n = Ac.shape[0]
    if method == "tustin":
        eye = np.eye(n)
        m = eye - 0.5 * h * Ac
        mi = np.linalg.inv(m)
        Ad = mi @ (eye + 0.5 * h * Ac)
        Bd = h * (mi @ Bc)
        Cd = Cc @ mi
        Dd = Dc + 0.5 * h * (Cc @ mi @ Bc)
        return Ad, Bd, Cd, Dd
    if method == "zoh":
        Ad, Bd = zoh(Ac, Bc, h)
        return Ad, Bd, Cc.copy(), Dc.copy()
    raise ValueError(f"discretization must be 'tustin' or 'zoh' (got {method!r})")
