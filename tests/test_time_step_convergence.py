"""The time step of load case 2.1 (experiments/002_load_case_2_1.py runs it at dt = 0.05 s).

The flexible, turbulent case's fatigue loads at 0.05 s against a 4 × finer step: the time
discretisation's part of the DELs must be far below the 10 % band that issue 5 compares with HAWC2
(and the ≈ 5 % spread between seeds). The full 6 × 1000 s batch, dt 0.01/0.02/0.04/0.05 s, is in
experiments/results/README.md (every DEL within 0.33 % of dt = 0.01 s at 0.05 s).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from harpy_jax import fatigue
from harpy_jax.wind.mann import mann_box


def _exp002():
    path = Path(__file__).resolve().parents[1] / "experiments" / "002_load_case_2_1.py"
    spec = importlib.util.spec_from_file_location("exp002", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _dels(mod, dt: float, box, duration: float, discard: float, dx: float, dyz: float):
    """Flapwise and edgewise root M_eq (thesis table 58's convention) and the 1-Hz m = 4 DELs of
    the tower-top tilt and yaw moments, blade 1, over the last ``duration − discard`` s."""
    turbine, case, model, op = mod.setup(duration, dt, rigid=False)
    one = mod.make_runner(model, op, case.n_steps, dx, dyz, 8.0, float(turbine.rotor.hub_height))
    outs = jax.jit(one)(box, jnp.asarray(1.0))
    keep = round(discard / dt)
    res = {}
    for name in ("root_mx", "root_my"):
        x = mod.tensile(np.asarray(outs[name])[keep:, 0])
        res[name] = float(fatigue.thesis_equivalent_moment(x, fatigue.rainflow_cycles(x)))
    for name in ("tilt_moment", "yaw_moment"):
        x = np.asarray(outs[name])[keep:]
        res[name] = float(fatigue.del_1hz(x, fatigue.rainflow_cycles(x), 4.0, duration - discard))
    return res


def test_load_case_2_1_dels_converged_at_its_time_step():
    """Flexible DTU 10 MW (case 2.0 with blade torsion, 40 sections), 8 m/s, shear 0.2, one Mann
    box (1024 × 32 × 32, the thesis's L, Γ, αε^{2/3}), 100 s with the first 30 s dropped, float64:
    every DEL at dt = 0.05 s within 1 % of the same run at dt = 0.0125 s."""
    mod = _exp002()
    duration, discard, dyz = 100.0, 30.0, 6.0
    dx = 8.0 * duration / 1024
    box = mann_box(jax.random.key(7), 0.124, nx=1024, ny=32, nz=32, dx=dx, dy=dyz, dz=dyz,
                   L=33.6, gamma=3.9)
    coarse = _dels(mod, 0.05, box, duration, discard, dx, dyz)
    fine = _dels(mod, 0.0125, box, duration, discard, dx, dyz)
    print({k: (coarse[k], fine[k], coarse[k] / fine[k] - 1.0) for k in coarse})
    for k in coarse:
        assert np.isfinite(coarse[k]) and coarse[k] > 0.0, (k, coarse[k])
        assert coarse[k] == pytest.approx(fine[k], rel=1e-2), (k, coarse[k], fine[k])
