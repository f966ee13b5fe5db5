"""A batch split over two host devices (:func:`harpy_jax.sim.simulate.batch_runner` with
``devices=2``) gives the vmapped batch's results: a scan from an unbatched carry with padding
(default run) and the simulator itself (slow). In a subprocess, since the host-device count must
be set before JAX's backend starts (this test session's has one device)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

PREAMBLE = """
import dataclasses
import sys
sys.path.insert(0, {tests!r})
from harpy_jax.sim.simulate import batch_runner, build, host_devices, run, with_sections
host_devices(2)
import jax
jax.config.update("jax_enable_x64", True)
import equinox as eqx
import jax.numpy as jnp
import numpy as np
assert len(jax.devices()) == 2, jax.devices()
"""

# A scan from an unbatched zero carry (as the simulator's), a batch of 4 and one padded to 4.
SCAN = """
def fn(m, x, u):
    def body(c, k):
        c = c + m * jnp.sin(x * k) + u
        return c, jnp.sum(c)
    c, ys = jax.lax.scan(body, jnp.zeros(x.shape), jnp.arange(1.0, 6.0))
    return c, ys
x = jnp.linspace(0.0, 1.0, 12).reshape(4, 3)
u = jnp.arange(4.0)
for n in (4, 3):
    ref = batch_runner(fn)(jnp.asarray(0.5), x[:n], u[:n])
    split = batch_runner(fn, devices=2)(jnp.asarray(0.5), x[:n], u[:n])
    for a, b in zip(split, ref):
        assert a.shape == b.shape and a.shape[0] == n, (a.shape, b.shape)
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    if n == 4:
        assert len(split[1].sharding.device_set) == 2, split[1].sharding
f = batch_runner(fn, devices=2)
y = f.compile(jnp.asarray(0.5), x[:3], u[:3])(jnp.asarray(0.5), x[:3], u[:3])
np.testing.assert_array_equal(np.asarray(y[0]), np.asarray(ref[0]))
print("SHARDED_OK")
"""

# The simulator: a rigid rotor (stage scan), 4 wind speeds, 10 steps from zero induction.
SIM = """
import harpy_jax as hj
from harpy_jax.sim.case import thesis_case
from test_step_outputs import _zero_induction_state
model, op = build(with_sections(hj.load_turbine("dtu_10mw"), 5), thesis_case("1.4", duration=0.2, flexible=False))
model = dataclasses.replace(model, unroll_stages=False)
s0 = _zero_induction_state(model)

def one(m, o):
    s, outs, _ = run(m, s0, o, 10)
    return s.azimuth, outs["aero_power"], outs["root_mx"]

ops = jax.vmap(lambda u: eqx.tree_at(lambda o: o.wind.speed, op, u))(jnp.linspace(6.0, 10.0, 4))
ref = batch_runner(one)(model, ops)
split = batch_runner(one, devices=2)(model, ops)
for a, b in zip(split, ref):
    assert a.shape == b.shape and a.shape[0] == 4, (a.shape, b.shape)
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=0)
assert len(split[1].sharding.device_set) == 2, split[1].sharding
assert np.ptp(np.asarray(ref[1][:, -1])) > 1e5  # the cases differ
print("SHARDED_OK")
"""


def _run(body):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    code = PREAMBLE.format(tests=str(REPO / "tests")) + body
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0 and "SHARDED_OK" in proc.stdout, proc.stderr[-3000:]


def test_split_batch_equals_vmapped_scan():
    """A function with a scan (the simulator's structure, cheap to compile), padding included."""
    _run(SCAN)


@pytest.mark.slow
def test_split_simulator_batch_equals_vmapped():
    """The simulator itself (rigid, stage scan) on 2 host devices against the vmapped batch."""
    _run(SIM)


def test_batch_runner_asks_for_host_devices():
    from harpy_jax.sim.simulate import batch_runner

    import jax

    with pytest.raises(ValueError, match="host_devices"):
        batch_runner(lambda m, x: x, devices=len(jax.devices()) + 1)
