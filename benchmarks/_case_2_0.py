"""The benchmarks' common case: thesis load case 2.0 on the built-in DTU 10 MW.

Imported by the benchmark scripts after they have set JAX's float64 switch (the imports here are
inside the function for that reason)."""

from __future__ import annotations


def case_2_0(*, duration: float = 10.0, flexible: bool = True):
    """``(turbine, model, op, state)``: the model and operation of thesis case 2.0 (flexible unless
    ``flexible=False``, ``duration`` simulated seconds) and its steady start
    (:func:`harpy_jax.sim.model.initial_state`, jit-compiled)."""
    import equinox as eqx

    import harpy_jax as hj
    from harpy_jax.sim.case import thesis_case
    from harpy_jax.sim.model import initial_state
    from harpy_jax.sim.simulate import build

    turbine = hj.load_turbine("dtu_10mw")
    model, op = build(turbine, thesis_case("2.0", duration=duration, flexible=flexible))
    return turbine, model, op, eqx.filter_jit(initial_state)(model, op)
