"""Fatigue: rainflow cycles on the host, differentiable equivalent loads in JAX.

Cycle identification is discrete, so it is done once on the host with the ``rainflow``
package (ASTM E1049-85 four-point counting with half cycles for the residue; chosen over
``fatpack`` because its ``extract_cycles`` returns each cycle's start and end *indices* in the
original series, which is exactly what is held fixed here). The ranges and means are then
gathered in JAX from those indices, S_j = |s[i_end] − s[i_start]|, M_j = (s[i_end] + s[i_start])/2,
so every equivalent load below is differentiable with respect to the signal (and through it to
any model parameter) with the cycle identification held fixed — the derivative a small change
of the signal has, as long as it does not reorder the turning points.

Equivalent loads (thesis §2.5 and §5.2.2):

* :func:`equivalent_load` — eq. 2.100 / 5.9: S_eq = [Σ_j n_j S_j^m / N_ref]^{1/m}, with n_j = 1
  for full cycles and 1/2 for half cycles, on ranges or amplitudes, optionally SWT-corrected.
* :func:`swt_amplitude` — Smith–Watson–Topper, eq. 5.8: S_ar = sqrt(S_a (S_a + S_m)), zero where
  the maximum S_a + S_m ≤ 0 (no tensile part: no damage).
* :func:`del_1hz` — the usual 1-Hz damage-equivalent load: ranges, N_ref = T·1 Hz.
* :func:`thesis_equivalent_moment` — table 58's M_y,eq: SWT amplitudes, m = 10, N_ref = 1e5.

Several signals (seeds): pass ``signal`` of shape (..., nt) and :func:`stack_cycles` of their
cycles; the sums run over all of them (the thesis pools its 6 × 10 min in one M_eq).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


class Cycles(NamedTuple):
    """Rainflow cycles as indices into the signal (held fixed); arrays of one shape.

    Attributes:
        i_start, i_end: indices of the two turning points of each cycle (int).
        count: 1.0 for a full cycle, 0.5 for a half cycle, 0.0 for padding.
    """

    i_start: np.ndarray
    i_end: np.ndarray
    count: np.ndarray


def rainflow_cycles(signal) -> Cycles:
    """Rainflow-count a 1-D signal on the host (``rainflow.extract_cycles``)."""
    import rainflow

    s = np.asarray(signal, dtype=np.float64)
    if s.ndim != 1:
        raise ValueError(f"rainflow_cycles: a 1-D signal, got shape {s.shape}")
    cyc = list(rainflow.extract_cycles(s))
    if not cyc:
        z = np.zeros(0, np.int64)
        return Cycles(z, z, np.zeros(0))
    _, _, count, i0, i1 = (np.asarray(c) for c in zip(*cyc))
    return Cycles(i0.astype(np.int64), i1.astype(np.int64), count.astype(np.float64))


def stack_cycles(cycles: list[Cycles], n: int | None = None) -> Cycles:
    """Pad several signals' cycles to a common length (count 0) and stack them: (k, n)."""
    n = max(len(c.count) for c in cycles) if n is None else n
    out = []
    for field in range(3):
        rows = []
        for c in cycles:
            a = np.asarray(c[field])
            pad = n - a.shape[0]
            if pad < 0:
                raise ValueError(f"stack_cycles: {a.shape[0]} cycles do not fit in n = {n}")
            rows.append(np.concatenate([a, np.zeros(pad, a.dtype)]))
        out.append(np.stack(rows))
    return Cycles(*out)


def cycle_ranges_means(signal, cycles: Cycles):
    """Ranges |s_end − s_start| and means (s_end + s_start)/2 of the cycles, in JAX.

    ``signal`` (..., nt); cycle arrays (..., n) with the same leading shape (or 1-D for a 1-D
    signal). Returns two arrays of the cycles' shape.
    """
    s = jnp.asarray(signal)
    i0 = jnp.asarray(cycles.i_start)
    i1 = jnp.asarray(cycles.i_end)
    a = jnp.take_along_axis(s, i0, axis=-1)
    b = jnp.take_along_axis(s, i1, axis=-1)
    d = b - a
    # |d| with a finite derivative at d = 0 (padding cycles point at the same sample)
    nz = d != 0
    rng = jnp.where(nz, jnp.abs(jnp.where(nz, d, 1.0)), 0.0)
    return rng, 0.5 * (a + b)


def swt_amplitude(amplitude, mean):
    """Smith–Watson–Topper equivalent fully reversed amplitude, thesis eq. 5.8:
    sqrt(S_a (S_a + S_m)); 0 where S_a (S_a + S_m) ≤ 0 (safe gradient)."""
    p = amplitude * (amplitude + mean)
    ok = p > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, p, 1.0)), 0.0)


def equivalent_load(signal, cycles: Cycles, m: float, n_ref: float, *,
                    amplitude: bool = False, swt: bool = False):
    """Equivalent constant-amplitude load, thesis eq. 2.100 / 5.9.

    S_eq = [Σ_j n_j S_j^m / N_ref]^{1/m}, summed over every cycle given (all seeds).

    Args:
        signal: (..., nt) load history; cycles: from :func:`rainflow_cycles` /
            :func:`stack_cycles` (held fixed).
        m: Wöhler exponent; n_ref: reference number of cycles N_ref (N_B in the thesis).
        amplitude: use amplitudes S_a = range/2 instead of ranges.
        swt: Smith–Watson–Topper mean correction (implies amplitudes, eq. 5.8).
    """
    rng, mean = cycle_ranges_means(signal, cycles)
    if swt:
        s = swt_amplitude(0.5 * rng, mean)
    elif amplitude:
        s = 0.5 * rng
    else:
        s = rng
    count = jnp.asarray(cycles.count, s.dtype)  # the signal's precision throughout
    # S_eq is homogeneous of degree 1 in the S_j, so S_eq = c [Σ n_j (S_j/c)^m / N_ref]^{1/m} for
    # any c > 0, with the same derivative when c is held constant. c = the largest S_j keeps the
    # m-th powers ≤ 1: unscaled, (1e7 N m)^10 overflows float32 (3.4e38) and, for m ≳ 20, float64.
    c = jax.lax.stop_gradient(jnp.max(jnp.where(count > 0, s, 0.0)))
    c = jnp.where(c > 0, c, 1.0)
    total = jnp.sum(count * (s / c) ** m)
    ok = total > 0  # no cycle with S_j > 0: S_eq = 0 with a finite (zero) derivative
    return jnp.where(ok, c * (jnp.where(ok, total, 1.0) / n_ref) ** (1.0 / m), 0.0)


def del_1hz(signal, cycles: Cycles, m: float, duration: float):
    """1-Hz damage-equivalent load on ranges: N_ref = duration [s] × 1 Hz (per signal
    duration; for several seeds pass the total duration)."""
    return equivalent_load(signal, cycles, m, duration * 1.0)


def thesis_equivalent_moment(signal, cycles: Cycles, m: float = 10.0, n_ref: float = 1e5):
    """Thesis table 58: SWT-corrected amplitudes (5.8) in eq. 5.9 with m = 10, N_B = 1e5."""
    return equivalent_load(signal, cycles, m, n_ref, swt=True)
