"""Inverse trigonometric functions as plain arithmetic, for the per-section hot path.

XLA's CPU backend evaluates ``atan2`` (and ``acos``, which it writes as an ``atan2``) of float64
one element at a time through a scalar library routine: ≈ 17 ns per element on the project's
machine, against ≈ 0.2 ns for an add and ≈ 0.4 ns for a division in a vectorised loop
(benchmarks/results/README.md, speed3). The unsteady BEM takes two per section and right-hand
side (the inflow angle φ and Prandtl's arccos), about a third of the batched right-hand side's
kernel time. The functions here are Cephes' ``atan`` (S. L. Moshier, Cephes Math Library
2.8, ``atan.c``: range reduction to |x| ≤ 0.66 by tan(π/4) and tan(3π/8) and a (4, 5) rational
approximation, relative error below 2.2e-16 in IEEE double) written with ``jnp.where`` instead of
branches, so XLA vectorises them with their neighbours. They agree with ``jnp.arctan2`` /
``jnp.arccos`` to a few units in the last place (tests/test_fastmath.py), and their derivatives
are the exact formulas (``jax.custom_jvp``), the same as lax's rules: like those, singular where
the function is (atan2 at (0, 0), arccos at ±1), so callers keep their double-``where`` guards.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

# Cephes atan.c, double precision: atan(x) = x + x z P(z)/Q(z), z = x², for |x| ≤ 0.66
_P = (-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
      -1.228866684490136173410e2, -6.485021904942025371773e1)
_Q = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
      4.853903996359136964868e2, 1.945506571482613964425e2)  # leading coefficient 1
_T3P8 = 2.41421356237309504880  # tan(3π/8)
_MOREBITS = 6.123233995736765886130e-17  # π/2 − fl(π/2)


def _atan_abs(a):
    """atan(a) for a ≥ 0 (or +inf), Cephes' reduction and rational approximation."""
    big = a > _T3P8
    mid = (a > 0.66) & ~big
    one = jnp.ones_like(a)
    # the reduced argument: −1/a above tan(3π/8), (a − 1)/(a + 1) between 0.66 and it
    num = jnp.where(big, -one, jnp.where(mid, a - 1.0, a))
    den = jnp.where(big, a, jnp.where(mid, a + 1.0, one))
    x = num / den
    z = x * x
    p = (((_P[0] * z + _P[1]) * z + _P[2]) * z + _P[3]) * z + _P[4]
    q = ((((z + _Q[0]) * z + _Q[1]) * z + _Q[2]) * z + _Q[3]) * z + _Q[4]
    r = x * (z * p / q) + x
    base = jnp.where(big, math.pi / 2, jnp.where(mid, math.pi / 4, 0.0))
    extra = jnp.where(big, _MOREBITS, jnp.where(mid, 0.5 * _MOREBITS, 0.0))
    return base + (r + extra)


@jax.custom_jvp
def atan2(y, x):
    """atan2(y, x) in [−π, π], elementwise (broadcasting like ``jnp.arctan2``; float arrays).

    The quadrant as in C's atan2 (the sign of a zero y picks ±π for x < 0); atan2(0, 0) = 0.
    """
    y, x = jnp.broadcast_arrays(jnp.asarray(y), jnp.asarray(x))
    ay, ax = jnp.abs(y), jnp.abs(x)
    # atan(|y|/|x|) in [0, π/2]; |x| = 0 gives |y|/0 = inf → π/2 (and 0/0 is avoided)
    both_zero = (ay == 0.0) & (ax == 0.0)
    t = _atan_abs(ay / jnp.where(both_zero, jnp.ones_like(ax), ax))
    t = jnp.where(x < 0.0, (math.pi - t) + 2.0 * _MOREBITS, t)
    t = jnp.where(both_zero, jnp.where(jnp.signbit(x), math.pi, 0.0), t)
    return jnp.where(jnp.signbit(y), -t, t)


@atan2.defjvp
def _atan2_jvp(primals, tangents):
    y, x = primals
    dy, dx = tangents
    out = atan2(y, x)
    return out, (x * dy - y * dx) / (x * x + y * y)


@jax.custom_jvp
def arccos(x):
    """arccos(x) in [0, π] for x in [−1, 1] (NaN outside), elementwise: atan2(√((1 − x)(1 + x)), x),
    XLA's own decomposition of acos with :func:`atan2`."""
    x = jnp.asarray(x)
    return atan2(jnp.sqrt((1.0 - x) * (1.0 + x)), x)


@arccos.defjvp
def _arccos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return arccos(x), -dx / jnp.sqrt((1.0 - x) * (1.0 + x))
