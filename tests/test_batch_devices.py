"""A batch split over two host devices (:func:`harpy_jax.sim.simulate.batch_runner` with
``devices=2``) gives the vmapped batch's results: in a subprocess, since the host-device count
must be set before JAX's backend starts (this test session's has one device)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

SCRIPT = textwrap.dedent(
    """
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
    import harpy_jax as hj
    from harpy_jax.sim.case import thesis_case
    from test_step_outputs import _zero_induction_state

    assert len(jax.devices()) == 2, jax.devices()
    model, op = build(with_sections(hj.load_turbine("dtu_10mw"), 5), thesis_case("1.4", duration=0.2, flexible=False))
    model = dataclasses.replace(model, unroll_stages=False)  # the stage scan: a quarter of the compile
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
    # A batch of 3 is padded to 4 and cut back (a cheap function: the padding, not the simulator).
    x = jnp.arange(6.0).reshape(3, 2)
    f = batch_runner(lambda m, r: (m * r, r.sum()), devices=2)
    y = f(jnp.asarray(2.0), x)
    np.testing.assert_array_equal(np.asarray(f.compile(jnp.asarray(2.0), x)(jnp.asarray(2.0), x)[0]), np.asarray(y[0]))
    np.testing.assert_array_equal(np.asarray(y[0]), 2.0 * np.asarray(x))
    np.testing.assert_array_equal(np.asarray(y[1]), np.asarray(x).sum(1))
    print("SHARDED_OK")
    """
)


def test_batch_split_over_two_host_devices_equals_vmapped():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", SCRIPT.format(tests=str(REPO / "tests"))], capture_output=True,
                          text=True, env=env, timeout=600)
    assert proc.returncode == 0 and "SHARDED_OK" in proc.stdout, proc.stderr[-3000:]


def test_batch_runner_asks_for_host_devices():
    from harpy_jax.sim.simulate import batch_runner

    import jax

    with pytest.raises(ValueError, match="host_devices"):
        batch_runner(lambda m, x: x, devices=len(jax.devices()) + 1)
