"""``harpy tune TUNE.toml``: gradient-based tuning (see :mod:`harpy_jax.tune.config`)."""

from __future__ import annotations


def add_arguments(p):
    p.add_argument("config", help="TUNE.toml (see harpy_jax.tune.config)")
    p.add_argument("--out", default=None, help="output folder (overrides the file's 'out')")
    p.add_argument("--gradient", default=None, choices=("auto", "forward", "reverse"),
                   help="gradient mode (overrides the file's [optimizer] gradient)")


def run(args) -> int:
    from ..tune.config import read_tune_config, run_config

    cfg = read_tune_config(args.config)
    if args.out:
        cfg.out = args.out
    if args.gradient:
        cfg.gradient = args.gradient
    res = run_config(cfg)
    print(f"tuned parameters: {res['params']}")
    if "heldout_objective_tuned" in res:
        print(f"held-out objective: {res['heldout_objective_start']:.6g} -> {res['heldout_objective_tuned']:.6g}")
    print(f"wrote {cfg.out}/log.jsonl, convergence.png, result.json")
    return 0
