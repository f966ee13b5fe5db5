"""Float32 runs against float64: the same case to float32's round-off.

The blade's finite-element modal analysis is ill-conditioned in float32 (its frequencies came out
up to 2.3 rad/s off and case 2.0's mean tower-top yaw moment −20 %);
:func:`harpy_jax.sim.structure.structural_inputs` runs it in float64 whatever the run's dtype.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import harpy_jax as hj
from harpy_jax.sim.structure import structural_inputs

REPO = Path(__file__).resolve().parents[1]


def _as_float32(tree):
    return jax.tree_util.tree_map(
        lambda x: jnp.asarray(x, jnp.float32) if isinstance(x, (np.ndarray, jax.Array))
        and jnp.issubdtype(x.dtype, jnp.floating) else x, tree)


def test_modal_inputs_of_a_float32_turbine_equal_float64():
    tb = hj.load_turbine("dtu_10mw")
    i64, s64, _ = structural_inputs(tb)
    i32, s32, _ = structural_inputs(_as_float32(tb))
    assert i32.omega.dtype == jnp.float32 and s32.phi_x.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(i32.omega), np.asarray(i64.omega), rtol=1e-6)
    for name in ("mass", "geometric"):
        a, b = np.asarray(getattr(i64, name)), np.asarray(getattr(i32, name))
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-6 * np.abs(a).max())
    for name in ("phi_x", "phi_y"):
        a, b = np.asarray(getattr(s64, name)), np.asarray(getattr(s32, name))
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-6 * np.abs(a).max())


_CASE = """
import json, sys
import jax
jax.config.update("jax_enable_x64", sys.argv[1] == "float64")
import numpy as np
import harpy_jax as hj
from harpy_jax.sim.case import thesis_case
from harpy_jax.sim.model import initial_state
from harpy_jax.sim.simulate import build, run
case = thesis_case("2.0", duration=10.0, torsion=False)
model, op = build(hj.load_turbine("dtu_10mw"), case)
_, outs, _ = run(model, initial_state(model, op), op, case.n_steps)
keys = ("aero_power", "thrust", "root_mx", "root_my", "tilt_moment", "yaw_moment")
sig = {k: np.asarray(outs[k], np.float64)[-100:].reshape(100, -1)[:, 0] for k in keys}
print(json.dumps({k: [float(np.mean(x)), float(np.max(np.abs(x)))] for k, x in sig.items()}))
"""


def _run(dtype):
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", _CASE, dtype], capture_output=True, text=True, env=env,
                         check=True, timeout=600)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_flexible_case_2_0_in_float32_equals_float64():
    """Thesis case 2.0, flexible, 10 s at dt = 0.02 s: the means over the last 2 s of power, thrust,
    blade 1's root moments and the tower-top tilt and yaw moments in a float32 process equal the
    float64 ones to 1e-4 of the largest |value| of the channel over those 2 s (the edgewise
    moment's mean is a small residue of its ±1e7 N m gravity cycle). Measured: 0.2e-6 (power) to
    2.3e-5 (yaw), float32's round-off carried along 500 steps; before the modal analysis ran in
    float64 the float32 means were off by 0.6 % (flapwise) to 20 % (yaw) of their values."""
    r64, r32 = _run("float64"), _run("float32")
    print(r64, r32)
    for k, (mean64, peak64) in r64.items():
        assert r32[k][0] == pytest.approx(mean64, abs=1e-4 * peak64), (k, r32[k], r64[k])
