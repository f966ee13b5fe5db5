"""experiments/003 (and 004): the ``--induction`` choice reaches the time model AND the steady BEM
that designs the controller, through the one mapping
:data:`harpy_jax.aero.unsteady_bem.STEADY_A_CT`."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax.aero.steady import steady_state
from harpy_jax.aero.unsteady_bem import INDUCTIONS, STEADY_A_CT, UnsteadyBEM, steady_a_ct
from harpy_jax.control import tuning
from harpy_jax.sim.case import Case
from harpy_jax.sim.simulate import bem_options, with_sections

N_SEC = 7
TSR = 8.5  # experiment 003's λ of K


def _experiment(name):
    path = Path(__file__).resolve().parents[1] / "experiments" / name
    spec = importlib.util.spec_from_file_location(name.split("_")[0], path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_steady_a_ct_covers_every_induction():
    """Every time-model induction has a steady momentum relation the steady solver accepts; the
    thesis's momentum/Glauert pairs with the solver's default, HAWC2's polynomial with "hawc2"."""
    assert set(STEADY_A_CT) == set(INDUCTIONS)
    assert steady_a_ct("thesis") == "glauert" and steady_a_ct("hawc2") == "hawc2"
    assert UnsteadyBEM(induction="hawc2_yaw").steady_a_ct == "hawc2"
    assert bem_options(Case(induction="hawc2")).steady_a_ct == "hawc2"
    with pytest.raises(ValueError, match="induction"):
        steady_a_ct("momentum")


def _designs(tb, min_pitch_winds=None):
    """experiments/003's ``closed_loop`` (rigid case) for each induction: ``{induction: (model,
    controller, cp)}``; with ``min_pitch_winds`` the minimum-pitch table at those winds, else none."""
    exp = _experiment("003_power_curve.py")
    out = {}
    for induction in ("thesis", "hawc2"):
        case = Case(duration=1.0, flexible=False, shear_exponent=0.0, induction=induction)
        model, op, cp = exp.closed_loop(tb, case, TSR, min_pitch_schedule=min_pitch_winds is not None,
                                        min_pitch_winds=min_pitch_winds)
        out[induction] = (model, op.control.controller, cp)
    return out


@pytest.fixture(scope="module")
def small():
    return with_sections(hj.load_turbine("dtu_10mw"), N_SEC)


def test_power_curve_induction_reaches_time_model_and_k(small):
    """experiments/003's ``closed_loop`` on a 7-section rigid DTU 10 MW, for each ``induction``:
    the time model runs that induction, and K (3.99) is that of the C_P at λ = 8.5 of the steady
    BEM with the matching ``a_ct`` (recomputed here with ``steady_state`` and
    ``tuning.optimal_mode_gain``). HAWC2's a(C_T) gives more C_P at λ (experiment 007: +1.6…2.8 %
    P at 7–11 m/s; 003 on 40 sections: C_P 0.4793 against 0.4704), so the two K differ."""
    radius = float(small.rotor.tip_radius)
    d = small.drivetrain
    k = {}
    for induction, (model, ctrl, cp) in _designs(small).items():
        assert model.bem.induction == induction  # the time model
        cp_ref = float(steady_state(small, 8.0, TSR * 8.0 / radius, 0.0, a_ct=STEADY_A_CT[induction]).cp)
        assert cp == pytest.approx(cp_ref, rel=1e-12)
        k_ref = float(tuning.optimal_mode_gain(cp_ref, TSR, radius, d.efficiency, d.gearbox_ratio))
        assert float(ctrl.optimal_mode_gain) == pytest.approx(k_ref, rel=1e-12)
        assert not ctrl.has_min_pitch_schedule
        k[induction] = float(ctrl.optimal_mode_gain)
    assert k["hawc2"] > 1.005 * k["thesis"]


@pytest.mark.slow  # ~55 s on 2 cores: two compilations of the minimum-pitch optimisation
def test_power_curve_induction_reaches_the_minimum_pitch_table(small):
    """The same designs with the minimum-pitch table at 5 and 6 m/s: each table pitch is the
    power maximum at 6 rpm of the steady BEM with the matching ``a_ct`` and not of the other one
    (the other design's pitch gives less power there), and HAWC2's a(C_T) lowers the table (003
    on 40 sections with torsion: 1.58°/0.51° against 1.95°/0.94° at 5/6 m/s; the .pwr 1.52°/0.46°)."""
    winds = np.asarray([5.0, 6.0])
    om_min = float(small.controller.min_rotor_speed)
    tables = {}
    for induction, (_, ctrl, _) in _designs(small, winds).items():
        np.testing.assert_array_equal(np.asarray(ctrl.min_pitch_wind), winds)
        tables[induction] = np.asarray(ctrl.min_pitch_table)
    tab_th, tab_h2 = tables["thesis"], tables["hawc2"]
    assert np.all(tab_th > tab_h2 + math.radians(0.2)) and np.all(tab_h2 > 0.0)
    for induction, own, other in (("thesis", tab_th, tab_h2), ("hawc2", tab_h2, tab_th)):
        a_ct = STEADY_A_CT[induction]
        for v, th_own, th_other in zip(winds, own, other):
            power = lambda th: float(steady_state(small, v, om_min, th, a_ct=a_ct).power_W)  # noqa: E731
            assert power(th_own) > power(th_other), (induction, v)
