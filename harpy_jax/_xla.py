"""XLA CPU settings the simulator is faster with, applied when :mod:`harpy_jax` is imported.

No JAX import here: the flags are read when JAX's backend starts (its first computation), so they
must be in ``XLA_FLAGS`` before that; imported after a first computation they change nothing.
"""

from __future__ import annotations

import os
from importlib import metadata

# Other XLA:CPU flags of jaxlib 0.10.2 tried on case 2.0 (flexible, 40 sections; one RK4 step,
# single and vmapped over 32 cases; process CPU time, each flag in its own process, 2026-12-18,
# speed3, machine shared at load 2–7): none is worth a default. Within the noise (±5 %):
# --xla_cpu_prefer_vector_width=512 and =128, --xla_cpu_use_fusion_emitters=false,
# --xla_cpu_enable_concurrency_optimized_scheduler=false, --xla_cpu_max_isa=AVX2,
# --xla_cpu_enable_fast_min_max=true, --xla_cpu_use_thunk_runtime=false (accepted, no effect),
# --xla_cpu_parallel_codegen_split_count=1. Rejected as unknown (fatal): --xla_cpu_use_multi_output_fusion,
# --xla_cpu_disable_loop_unrolling, --xla_cpu_disable_slp_vectorizer. --xla_cpu_enable_fast_math=true
# with every --xla_cpu_fast_math_honor_{nans,infs,division,functions}=false (2026-12-25, idle machine,
# `taskset -c 1 python benchmarks/step_cpu.py --dtype float32 --batch 32 --steps 300 --chunks 2`,
# alternated with the default twice): 41.3 / 45.1 against 40.4 / 43.4 µs per case-step, so no gain,
# and it changes the results (power after 600 steps −7.5e-5 relative) and drops NaN/inf handling.
YNN_OFF_FLAG = "--xla_cpu_experimental_ynn_fusion_type="
# the jaxlib releases whose XLA knows the flag and where it was measured (an unknown XLA flag is
# a fatal error, so other releases are left alone)
_YNN_FLAG_JAXLIB = ((0, 10),)


def no_ynn_fusions() -> None:
    """Keep XLA's CPU backend from handing elementwise + reduce patterns to YNNPACK (appends
    ``--xla_cpu_experimental_ynn_fusion_type=`` to ``XLA_FLAGS``; process-wide, so before the first
    JAX computation). The simulator's right-hand side has many length-3 reductions (3 × 3 frame
    products over blades × sections); XLA turns them into YNNPACK kernels that are slower than its
    own fused loops: case 2.0 on the 2-core machine, idle, 118 × → 144 × real time for one case and
    72 × → 322 × aggregate for 8 cases (benchmarks/results/README.md). The results are the same to
    round-off. Idempotent."""
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_experimental_ynn_fusion_type" not in flags:
        os.environ["XLA_FLAGS"] = (flags + " " + YNN_OFF_FLAG).strip()


def apply_defaults() -> None:
    """:func:`no_ynn_fusions` on the jaxlib releases that know the flag, unless the environment
    variable ``HARPY_KEEP_YNN`` is set (to any non-empty value)."""
    if os.environ.get("HARPY_KEEP_YNN"):
        return
    try:
        version = tuple(int(x) for x in metadata.version("jaxlib").split(".")[:2])
    except (metadata.PackageNotFoundError, ValueError):
        return
    if version in _YNN_FLAG_JAXLIB:
        no_ynn_fusions()
