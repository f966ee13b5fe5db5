"""Value and gradient of the tuning objective, by reverse or by forward mode.

:func:`value_and_grad` is what the tuning engine (:mod:`~harpy_jax.tune.optimize`) and the
benchmarks take a value-and-gradient with:

* ``"reverse"`` — :func:`jax.value_and_grad`: one backward pass, whatever the number of
  parameters, but the time loop's residuals are stored (bounded by the checkpointing of
  :func:`~harpy_jax.tune.loop.run_reduced`) and the backward pass costs several forwards;
* ``"forward"`` — the parameters flattened (:func:`jax.flatten_util.ravel_pytree`: scalar leaves
  and arrays alike), one :func:`jax.jvp` along each basis direction, the k tangents ``vmap``-ed
  (``jax.jacfwd``'s scheme, with the value computed once): nothing is stored, memory ≈ the
  forward's, cost ≈ a forward plus k vectorised tangents — the choice for a few controller gains;
* ``"auto"`` — forward when the parameters hold at most :data:`FORWARD_MAX_PARAMS` scalars, else
  reverse (:func:`resolve_mode`).

The rainflow cycle identification of the DEL terms (a host callback on the signal with its
gradient stopped, :func:`~harpy_jax.tune.objective.current_cycles`) sees only primal values in
either mode, so the cycles are held fixed and the DEL derivatives are the same.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from .._errors import InputError

GRADIENT_MODES = ("auto", "reverse", "forward")
# "auto" takes forward mode up to this many scalar parameters. Measured (benchmarks/grad_memory.py
# --duration 60 --crossover 1,2,4,8, the 40-section flexible closed loop, shared machine; see
# benchmarks/results/README.md, grad_memory): value and gradient / forward = 3.4, 5.0, 5.2, 9.2 ×
# for k = 1, 2, 4, 8 directions against 5.9 × for reverse mode (8 parameters; 6.8 × with 2 at
# 600 s); forward mode's memory stays ≈ the forward's (1.9–2.3 GB against reverse's 4.8 GB). At
# 4 gains on experiment 005's scaled case (9 sections, 12 s seeds) reverse mode was the faster
# (0.75 s against 1.0–1.14 s per value and gradient), so "auto" takes forward mode up to 2.
FORWARD_MAX_PARAMS = 2


def n_scalars(params) -> int:
    """The number of scalars in the pytree's array leaves."""
    return int(sum(np.size(x) for x in jax.tree_util.tree_leaves(params)))


def resolve_mode(mode: str, params, error_path: str = "tune", field: str = "gradient") -> str:
    """"reverse" or "forward" for ``mode`` ("auto": forward for ≤ :data:`FORWARD_MAX_PARAMS`
    scalars in ``params``); a bad ``mode`` is an :class:`InputError` naming ``error_path``/``field``."""
    if mode not in GRADIENT_MODES:
        raise InputError(error_path, field, f"one of {GRADIENT_MODES}", mode)
    if mode == "auto":
        return "forward" if n_scalars(params) <= FORWARD_MAX_PARAMS else "reverse"
    return mode


def value_and_grad(fn, mode: str = "reverse", *, argnums: int = 0, has_aux: bool = False):
    """``fn``'s value and gradient with respect to argument ``argnums`` (a pytree of float
    arrays), as :func:`jax.value_and_grad` returns them, by ``mode`` "reverse" or "forward"
    (module docstring; resolve "auto" with :func:`resolve_mode` first)."""
    if mode == "reverse":
        return jax.value_and_grad(fn, argnums=argnums, has_aux=has_aux)
    if mode != "forward":
        raise ValueError(f"value_and_grad: mode 'reverse' or 'forward', got {mode!r}")

    def vg(*args, **kwargs):
        flat, unravel = ravel_pytree(args[argnums])
        if flat.size == 0:
            raise ValueError("value_and_grad: no parameters to differentiate")

        def f(xf):
            a = list(args)
            a[argnums] = unravel(xf)
            out = fn(*a, **kwargs)
            return out if has_aux else (out, None)

        def along(t):
            return jax.jvp(f, (flat,), (t,), has_aux=True)

        # the primal (value, aux) does not depend on the tangent: computed once, not batched
        val, dval, aux = jax.vmap(along, out_axes=(None, 0, None))(jnp.eye(flat.size, dtype=flat.dtype))
        grad = unravel(dval)
        return ((val, aux), grad) if has_aux else (val, grad)

    return vg
