"""The tower mode of the LPV design model (``model.tower``, issue 11).

The plant has a first fore-aft tower mode (:mod:`wtftc.turbine.tower`) that the
paper's design model lacks. With ``model.tower: turbine`` the model carries it
as states x_t, x_t'; these tests pin its linearisation to the nonlinear
thrust and torque of the plant (twin implementations, one test), and check
that ``rigid`` and a turbine without a tower give the paper's nine states.
"""

from __future__ import annotations

import numpy as np
import pytest

from wtftc.config import load_controller, load_turbine
from wtftc.lpv.design import model_from_config
from wtftc.lpv.model import STATE_NAMES, TOWER_STATE_NAMES, state_scaling
from wtftc.lpv.settings import LPVModelSettings, LPVScaling
from wtftc.turbine.aero import aerodynamic_torque, load_surface, thrust
from wtftc.turbine.operating_point import operating_point

TURBINE = load_turbine("sloth2010")
SURFACE = load_surface(TURBINE.aerodynamics)


def _with_model(cfg, tower: str):
    return cfg.model_copy(update={"model": LPVModelSettings(tower=tower)})


@pytest.mark.parametrize("v", [18.0, 21.5, 25.0])
def test_thrust_derivatives_match_the_plant_thrust(v):
    """dF/dv, dF/dbeta, dF/domega_r of the operating point (Ct's gradient by central differences, then the
    chain rule) against central differences of the plant's own thrust function F(v, omega_r, beta)."""
    op = operating_point(v, TURBINE, SURFACE)

    def F(dv=0.0, dw=0.0, db=0.0):
        return float(thrust(v + dv, op.omega_r + dw, op.beta + db, TURBINE, SURFACE))

    fd = {
        "dF_dv": (F(dv=1e-4) - F(dv=-1e-4)) / 2e-4,
        "dF_domega_r": (F(dw=1e-5) - F(dw=-1e-5)) / 2e-5,
        "dF_dbeta": (F(db=1e-6) - F(db=-1e-6)) / 2e-6,
    }
    assert op.F == pytest.approx(F(), rel=1e-12)
    for k, ref in fd.items():
        assert getattr(op, k) == pytest.approx(ref, rel=1e-6), k


def test_tower_rows_are_the_linearised_plant():
    """At the box centre (where the affine fits are exact up to their stated error), the tower rows of A
    and the relative-wind term of (2) equal finite differences of the plant's nonlinear equations:
    m_t*x'' = F(v - x', omega_r, beta) - m_t*omega_t^2*x - 2*zeta_t*omega_t*m_t*x', and
    J_r*omega_r_dot = T_a(v - x', ...) + ..."""
    cfg = _with_model(load_controller("aftc"), "turbine")
    model = model_from_config(cfg, TURBINE, SURFACE)
    assert model.state_names == STATE_NAMES + TOWER_STATE_NAMES
    v, tf = model.centres
    A = model.physical_plant((v, tf))[0]
    assert A.shape == (11, 11)
    op = operating_point(float(v), TURBINE, SURFACE)
    tw, jr = TURBINE.tower, TURBINE.drive_train.rotor_inertia
    h = 1e-4

    def F(dv=0.0, dw=0.0, db=0.0):
        return float(thrust(v + dv, op.omega_r + dw, op.beta + db, TURBINE, SURFACE))

    def Ta(dv=0.0):
        return float(aerodynamic_torque(v + dv, op.omega_r, op.beta, TURBINE, SURFACE))

    fit_tol = max(model.fit[k]["max_rel_error"] for k in model.fit) + 1e-6
    i_r, i_b, i_d, i_x, i_v = (model.state_names.index(n) for n in ("omega_r", "beta", "x_D", "x_t", "x_t_dot"))
    dFdv = (F(dv=h) - F(dv=-h)) / (2 * h)
    expected = {
        (i_v, i_x): -(tw.omega**2),
        (i_v, i_v): -2 * tw.damping_ratio * tw.omega - dFdv / tw.modal_mass,  # x' lowers the relative wind
        (i_v, i_d): dFdv / tw.modal_mass,
        (i_v, i_b): (F(db=1e-6) - F(db=-1e-6)) / 2e-6 / tw.modal_mass,
        (i_v, i_r): (F(dw=1e-5) - F(dw=-1e-5)) / 2e-5 / tw.modal_mass,
        (i_x, i_v): 1.0,
        (i_r, i_v): -(Ta(h) - Ta(-h)) / (2 * h) / jr,
    }
    for (i, j), ref in expected.items():
        assert A[i, j] == pytest.approx(ref, rel=fit_tol, abs=1e-12), (model.state_names[i], model.state_names[j])
    # the rest of the tower rows and columns are zero: nothing else couples to the tower
    mask = np.zeros_like(A, bool)
    mask[[i_x, i_v], :] = True
    mask[:, [i_x, i_v]] = True
    for (i, j) in expected:
        mask[i, j] = False
    assert np.all(A[mask] == 0.0), np.argwhere(A * mask)
    # the mode: near the structural frequency, damped by the aerodynamics beyond the structural 1 %
    ev = np.linalg.eigvals(A)
    mode = ev[np.argmin(np.abs(np.abs(ev) - tw.omega))]
    assert abs(abs(mode) - tw.omega) < 0.05 * tw.omega
    zeta = -mode.real / abs(mode)
    assert tw.damping_ratio < zeta < tw.damping_ratio + dFdv / (2 * tw.modal_mass * tw.omega) + 0.01


def test_rigid_and_towerless_turbines_give_the_paper_states():
    cfg = load_controller("aftc")
    assert cfg.model.tower == "turbine"  # the shipped design model follows the plant
    rigid = model_from_config(_with_model(cfg, "rigid"), TURBINE, SURFACE)
    assert rigid.state_names == STATE_NAMES and rigid.plant.A0.shape == (9, 9)
    no_tower = TURBINE.model_copy(update={"tower": TURBINE.tower.model_copy(update={"enabled": False})})
    m = model_from_config(cfg, no_tower, SURFACE)
    assert m.state_names == STATE_NAMES
    np.testing.assert_array_equal(m.plant.A0, rigid.plant.A0)
    # the first nine states are the paper's, unchanged by the tower except the relative-wind term of (2)
    tower = model_from_config(cfg, TURBINE, SURFACE)
    d = tower.plant.A0[:9, :9] - rigid.plant.A0
    assert np.all(d == 0.0)


def test_tower_scaling_keys():
    s = LPVScaling(tower_x_m=0.2, tower_v_m_s=0.3)
    np.testing.assert_array_equal(state_scaling(s, tower=True)[-2:], [0.2, 0.3])
    assert state_scaling(s).size == 9


def test_bad_tower_value_names_the_allowed_ones():
    with pytest.raises(ValueError, match="turbine.*rigid|rigid.*turbine"):
        LPVModelSettings(tower="flexible")
