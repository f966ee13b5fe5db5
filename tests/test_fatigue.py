"""Fatigue (harpy_jax.fatigue) against the rainflow package's own counts, fatpack's
independent rainflow, analytic sine loads, and central finite differences."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import rainflow

from harpy_jax import fatigue


def _signal(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.05
    return 3.0 + np.sin(0.7 * t) + 0.4 * np.sin(3.1 * t + 1.0) + 0.3 * rng.standard_normal(n)


def _lib_del(s, m, n_ref):
    """The library's own DEL: its (range, count) histogram in eq. 2.100."""
    rc = rainflow.count_cycles(s)
    return (sum(c * r**m for r, c in rc) / n_ref) ** (1.0 / m)


@pytest.mark.parametrize("m", [3.0, 4.0, 10.0, 12.0])
def test_del_matches_library(m):
    s = _signal()
    cyc = fatigue.rainflow_cycles(s)
    got = float(fatigue.del_1hz(jnp.asarray(s), cyc, m, duration=100.0))
    ref = _lib_del(s, m, 100.0)
    assert got == pytest.approx(ref, rel=1e-3)
    assert got == pytest.approx(ref, rel=1e-12)  # (same cycles: exact)


def test_ranges_agree_with_fatpack():
    """An independent rainflow (fatpack's four-point counting on the same reversals, residue as
    half cycles) gives the same damage sum."""
    fatpack = pytest.importorskip("fatpack")
    s = _signal(seed=4)
    cyc = fatigue.rainflow_cycles(s)
    rng, _ = fatigue.cycle_ranges_means(jnp.asarray(s), cyc)
    ours = float(jnp.sum(jnp.asarray(cyc.count) * rng**4))
    # exact reversals (fatpack's find_reversals bins the signal into k = 64 classes)
    rev = np.array([v for _, v in rainflow.reversals(s)])
    full, residue = fatpack.find_rainflow_cycles(rev)  # (n, 2) start/end values, full cycles
    res_r = np.abs(np.diff(residue))
    theirs = np.sum(np.abs(full[:, 1] - full[:, 0]) ** 4) + 0.5 * np.sum(res_r**4)
    assert ours == pytest.approx(theirs, rel=1e-3)


def test_sine_analytic_and_swt():
    """A sine of amplitude A and mean M over k periods: k full cycles of range 2A, mean M.
    Ranges DEL_1Hz = 2A (k/T)^{1/m}; SWT amplitude sqrt(A (A + M)) (thesis eq. 5.8)."""
    A, M, k, T = 2.0, 1.5, 50, 100.0
    t = np.linspace(0, T, 20001)
    s = M - A * np.cos(2 * np.pi * k * t / T)  # trough to trough: every range is 2A
    cyc = fatigue.rainflow_cycles(s)
    assert float(np.sum(cyc.count)) == pytest.approx(k, abs=1e-12)
    m = 10.0
    n_full = float(np.sum(cyc.count))
    assert float(fatigue.del_1hz(s, cyc, m, T)) == pytest.approx(2 * A * (n_full / T) ** (1 / m),
                                                                  rel=1e-6)
    eq = float(fatigue.thesis_equivalent_moment(s, cyc, m=m, n_ref=1e5))
    assert eq == pytest.approx(np.sqrt(A * (A + M)) * (n_full / 1e5) ** (1 / m), rel=1e-6)
    # no tensile part: zero SWT damage with a finite gradient
    g = jax.grad(lambda a: fatigue.swt_amplitude(a, -3.0 * a))(1.0)
    assert float(g) == 0.0 and float(fatigue.swt_amplitude(1.0, -3.0)) == 0.0


def test_gradient_vs_finite_differences_cycles_fixed():
    s = _signal(n=600, seed=2)
    cyc = fatigue.rainflow_cycles(s)
    f = lambda x: fatigue.equivalent_load(x, cyc, 10.0, 1e5, swt=True)  # noqa: E731
    g = np.asarray(jax.grad(f)(jnp.asarray(s)))
    assert np.all(np.isfinite(g))
    idx = np.unique(np.concatenate([cyc.i_start[:5], cyc.i_end[-5:], [1, 2]]))
    h = 1e-6
    for i in idx:
        e = np.zeros_like(s)
        e[i] = h
        fd = (float(f(s + e)) - float(f(s - e))) / (2 * h)
        assert g[i] == pytest.approx(fd, rel=1e-5, abs=1e-9)
        # the held-fixed derivative is the true one: re-counting the perturbed signals
        # gives the same cycles here, so the FD of the full pipeline agrees too
        rp = float(fatigue.equivalent_load(s + e, fatigue.rainflow_cycles(s + e), 10.0, 1e5,
                                           swt=True))
        rm = float(fatigue.equivalent_load(s - e, fatigue.rainflow_cycles(s - e), 10.0, 1e5,
                                           swt=True))
        assert g[i] == pytest.approx((rp - rm) / (2 * h), rel=1e-5, abs=1e-9)


def test_several_seeds_pooled():
    sigs = [_signal(n=500 + 50 * i, seed=i) for i in range(3)]
    n = max(len(x) for x in sigs)
    padded = np.stack([np.concatenate([x, np.full(n - len(x), x[-1])]) for x in sigs])
    cycs = fatigue.stack_cycles([fatigue.rainflow_cycles(x) for x in sigs])
    pooled = float(fatigue.equivalent_load(padded, cycs, 4.0, 1000.0))
    tot = sum(sum(c * r**4 for r, c in rainflow.count_cycles(x)) for x in sigs)
    assert pooled == pytest.approx((tot / 1000.0) ** 0.25, rel=1e-10)
    # vmap over seeds of per-seed DELs
    per = jax.vmap(lambda x, a, b, c: fatigue.del_1hz(x, fatigue.Cycles(a, b, c), 4.0, 25.0))(
        jnp.asarray(padded), *(jnp.asarray(a) for a in cycs))
    for i, x in enumerate(sigs):
        assert float(per[i]) == pytest.approx(_lib_del(x, 4.0, 25.0), rel=1e-10)


@pytest.mark.slow
def test_chord_gradient_of_thesis_del_matches_fixed_cycle_fd():
    """d(M_y,eq)/d(chord scale) of a short turbulent run (rigid DTU 10 MW, 9 sections, 12 s at
    0.05 s, the last 10 s used, a 256 × 16 × 16 Mann box, float64) by jax.jvp equals the central difference taken
    with the rainflow cycles held fixed (experiments/002's chord_gradient)."""
    import importlib.util
    from pathlib import Path

    from harpy_jax.wind.mann import mann_box

    path = Path(__file__).resolve().parents[1] / "experiments" / "002_load_case_2_1.py"
    spec = importlib.util.spec_from_file_location("exp002", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    turbine, case, model, op = mod.setup(12.0, 0.05, rigid=True, n_sections=9)
    dx, dyz = 8.0 * 12.0 / 256, 12.0
    box = mann_box(jax.random.key(4), 0.124, nx=256, ny=16, nz=16, dx=dx, dy=dyz, dz=dyz,
                   L=33.6, gamma=3.9).astype(jnp.float64)
    one = mod.make_runner(model, op, case.n_steps, dx, dyz, 8.0, float(turbine.rotor.hub_height))
    g = mod.chord_gradient(one, box, keep=case.n_steps // 6, h=1e-4)
    print(g)
    assert g["cycles"] >= 3, g
    assert np.isfinite(g["dMy_eq_dchord_scale_ad"]), g
    # a larger chord loads the blade more: M_eq grows roughly in proportion
    assert 0.3 * g["My_eq_Nm"] < g["dMy_eq_dchord_scale_ad"] < 3 * g["My_eq_Nm"], g
    assert g["rel_diff"] < 1e-5, g


def test_float32_large_loads_do_not_overflow():
    """Blade-root moments of ~1e7 N m at m = 10 (thesis table 58): the m-th powers of the
    amplitudes (~1e70) are far beyond float32's 3.4e38; the equivalent loads stay finite and equal
    the float64 ones to float32's round-off, and so do their gradients."""
    s64 = 1.6e7 + 4e6 * (_signal() - 3.0)
    cyc = fatigue.rainflow_cycles(s64)
    s32 = jnp.asarray(s64, jnp.float32)
    for f in (lambda x: fatigue.thesis_equivalent_moment(x, cyc),
              lambda x: fatigue.del_1hz(x, cyc, 10.0, 100.0),
              lambda x: fatigue.equivalent_load(x, cyc, 25.0, 1e5)):
        v64, g64 = jax.value_and_grad(f)(jnp.asarray(s64))
        v32, g32 = jax.value_and_grad(f)(s32)
        assert v32.dtype == jnp.float32 and np.isfinite(float(v32)), v32
        assert float(v32) == pytest.approx(float(v64), rel=1e-5)
        assert np.all(np.isfinite(np.asarray(g32)))
        np.testing.assert_allclose(np.asarray(g32), np.asarray(g64), rtol=1e-3, atol=1e-4 * float(np.max(np.abs(g64))))


def test_no_cycles_gives_zero_with_finite_gradient():
    """A constant signal has no cycle with a range: S_eq = 0 and its gradient is finite."""
    x = jnp.full((50,), 3.0)
    cyc = fatigue.rainflow_cycles(np.asarray(x) + 1e-3 * np.sin(np.arange(50.0)))
    v, g = jax.value_and_grad(lambda y: fatigue.del_1hz(y, cyc, 4.0, 50.0))(x)
    assert float(v) == 0.0
    assert np.all(np.isfinite(np.asarray(g)))
