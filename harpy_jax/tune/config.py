"""``harpy tune TUNE.toml``: the tuning run's configuration, read strictly, and the run itself.

A TUNE.toml (every key optional; SI, angles in radians)::

    name = "pitch gains"
    turbine = "dtu_10mw"
    n_sections = 9                 # resample the blade to this many sections (0: the ae file's)
    flexible = false               # the flexible structure (else rigid)
    dt = 0.02
    duration = 60.0                # per seed [s]
    spinup = 10.0                  # left out of every term [s]
    checkpoint = "segments"        # "none" | "segments" | "recursive"
    segment = 0                    # steps per segment / checkpoints (0: ⌈√n⌉)
    out = "tune_out"               # folder for log.jsonl, convergence.png, result.json

    [wind]
    speeds = [14.0, 16.0, 18.0]    # seed i runs at speeds[i % len(speeds)]
    train_seeds = [1, 2, 3, 4]
    heldout_seeds = [101, 102]
    i_ref = 0.14                   # IEC turbulence class reference intensity
    ny = 8                         # box points across the rotor (ny = nz)

    [params]
    names = ["controller.pitch_kp", "controller.pitch_ki"]  # dotted paths into the Plant

    [objective]
    weights = {root_My_DEL_Nm = 1.0, tower_fa_DEL_Nm = 1.0, speed_penalty = 1.0}
    normalise = true               # divide each term by its value for the starting plant
    method = "penalty"             # or "augmented_lagrangian"
    rho = 1e4
    constraints = [{term = "energy_J", sense = "ge", relative = 0.995}]  # or bound = value

    [optimizer]
    iterations = 10
    batch = 2                      # seeds per iteration
    learning_rate = {pitch = 0.05, torque = 0.05, design = 0.02}
    bounds = {pitch = [0.2, 5.0], torque = [0.2, 5.0], design = [0.5, 1.5]}  # relative to start
    seed = 0
    parametrisation = "relative"   # or "log": adam steps on log(p / p0), factors (every start non-zero)
    schedule = "constant"          # or "cosine" | "exponential": the rate decayed over the iterations
    final_lr = 0.1                 # decayed schedules: the last step's rate / learning_rate
    variance_reduction = "none"    # or "saga" | "sag": one seed per iteration, a table of every seed's terms
    average = 0.0                  # EMA decay of the iterates (0: none)
    optimizer = "adam"             # or "sgd"
    result = "best"                # the best iterate by the full training objective, or "last"
    gradient = "auto"              # or "forward" | "reverse": value and gradient by forward mode (a few
                                   # parameters) or reverse mode; auto: forward for <= 2 scalars

Wrong keys, types and values raise :class:`harpy_jax.InputError` naming the file and field.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from .._errors import InputError, check_keys, read_toml
from .loop import CHECKPOINT_MODES
from .objective import TERMS

_KEYS = {
    "": {"name", "turbine", "n_sections", "flexible", "dt", "duration", "spinup", "checkpoint", "segment", "out",
         "wind", "params", "objective", "optimizer"},
    "wind": {"speeds", "train_seeds", "heldout_seeds", "i_ref", "ny"},
    "params": {"names"},
    "objective": {"weights", "normalise", "method", "rho", "constraints"},
    "optimizer": {"iterations", "batch", "learning_rate", "bounds", "seed", "parametrisation", "schedule", "final_lr",
                  "variance_reduction", "average", "optimizer", "result", "gradient"},
}


@dataclass
class TuneConfig:
    """A parsed TUNE.toml (module docstring)."""

    name: str = "tune"
    turbine: str = "dtu_10mw"
    n_sections: int = 9
    flexible: bool = False
    dt: float = 0.02
    duration: float = 60.0
    spinup: float = 10.0
    checkpoint: str = "segments"
    segment: int = 0
    out: str = "tune_out"
    speeds: list = field(default_factory=lambda: [14.0, 16.0, 18.0])
    train_seeds: list = field(default_factory=lambda: [1, 2, 3, 4])
    heldout_seeds: list = field(default_factory=lambda: [101, 102])
    i_ref: float = 0.14
    ny: int = 8
    params: list = field(default_factory=lambda: ["controller.pitch_kp", "controller.pitch_ki"])
    weights: dict = field(default_factory=lambda: {"root_My_DEL_Nm": 1.0, "tower_fa_DEL_Nm": 1.0,
                                                   "speed_penalty": 1.0})
    normalise: bool = True
    method: str = "penalty"
    rho: float = 1e4
    constraints: list = field(default_factory=lambda: [{"term": "energy_J", "sense": "ge", "relative": 0.995}])
    iterations: int = 10
    batch: int = 2
    learning_rate: dict = field(default_factory=dict)
    bounds: dict = field(default_factory=dict)
    seed: int = 0
    parametrisation: str = "relative"
    schedule: str = "constant"
    final_lr: float = 0.1
    variance_reduction: str = "none"
    average: float = 0.0
    optimizer: str = "adam"
    result: str = "best"
    gradient: str = "auto"


def _num(path, key, v, *, integer=False, positive=False):
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok:
        raise InputError(path, key, "an integer" if integer else "a number", v)
    if positive and v <= 0:
        raise InputError(path, key, "a positive number", v)
    return v


def read_tune_config(path) -> TuneConfig:
    path = Path(path)
    data = read_toml(path)
    check_keys(path, data, _KEYS)
    cfg = TuneConfig()
    for k in ("name", "turbine", "out"):
        if k in data:
            if not isinstance(data[k], str):
                raise InputError(path, k, "a string", data[k])
            setattr(cfg, k, data[k])
    if "flexible" in data:
        if not isinstance(data["flexible"], bool):
            raise InputError(path, "flexible", "true or false", data["flexible"])
        cfg.flexible = data["flexible"]
    for k in ("dt", "duration"):
        if k in data:
            setattr(cfg, k, float(_num(path, k, data[k], positive=True)))
    if "spinup" in data:
        cfg.spinup = float(_num(path, "spinup", data["spinup"]))
        if not 0 <= cfg.spinup < cfg.duration:
            raise InputError(path, "spinup", f"0 <= spinup < duration ({cfg.duration})", cfg.spinup)
    for k in ("n_sections", "segment"):
        if k in data:
            setattr(cfg, k, int(_num(path, k, data[k], integer=True)))
    if "checkpoint" in data:
        if data["checkpoint"] not in CHECKPOINT_MODES:
            raise InputError(path, "checkpoint", f"one of {CHECKPOINT_MODES}", data["checkpoint"])
        cfg.checkpoint = data["checkpoint"]
    w = data.get("wind", {})
    if "speeds" in w:
        if not isinstance(w["speeds"], list) or not w["speeds"]:
            raise InputError(path, "wind.speeds", "a non-empty list of wind speeds [m/s]", w["speeds"])
        cfg.speeds = [float(_num(path, "wind.speeds", v, positive=True)) for v in w["speeds"]]
    for k in ("train_seeds", "heldout_seeds"):
        if k in w:
            if not isinstance(w[k], list):
                raise InputError(path, f"wind.{k}", "a list of integer seeds", w[k])
            setattr(cfg, k, [int(_num(path, f"wind.{k}", v, integer=True)) for v in w[k]])
    if not cfg.train_seeds:
        raise InputError(path, "wind.train_seeds", "at least one seed", cfg.train_seeds)
    if "i_ref" in w:
        cfg.i_ref = float(_num(path, "wind.i_ref", w["i_ref"], positive=True))
    if "ny" in w:
        cfg.ny = int(_num(path, "wind.ny", w["ny"], integer=True, positive=True))
    pr = data.get("params", {})
    if "names" in pr:
        if not isinstance(pr["names"], list) or not pr["names"] or not all(isinstance(s, str) for s in pr["names"]):
            raise InputError(path, "params.names", "a non-empty list of dotted paths (e.g. 'controller.pitch_kp')",
                             pr["names"])
        cfg.params = pr["names"]
    for n in cfg.params:
        head = n.split(".")[0]
        if head not in ("controller", "design"):
            raise InputError(path, "params.names", "paths starting with 'controller.' or 'design.'", n)
    ob = data.get("objective", {})
    if "weights" in ob:
        if not isinstance(ob["weights"], dict) or not ob["weights"]:
            raise InputError(path, "objective.weights", "a table term = weight", ob["weights"])
        for k, v in ob["weights"].items():
            if k not in TERMS:
                raise InputError(path, f"objective.weights.{k}", f"one of {TERMS}", k)
            _num(path, f"objective.weights.{k}", v)
        cfg.weights = {k: float(v) for k, v in ob["weights"].items()}
    if "normalise" in ob:
        if not isinstance(ob["normalise"], bool):
            raise InputError(path, "objective.normalise", "true or false", ob["normalise"])
        cfg.normalise = ob["normalise"]
    if "method" in ob:
        if ob["method"] not in ("penalty", "augmented_lagrangian"):
            raise InputError(path, "objective.method", "'penalty' or 'augmented_lagrangian'", ob["method"])
        cfg.method = ob["method"]
    if "rho" in ob:
        cfg.rho = float(_num(path, "objective.rho", ob["rho"], positive=True))
    if "constraints" in ob:
        cons = ob["constraints"]
        if not isinstance(cons, list):
            raise InputError(path, "objective.constraints", "a list of tables", cons)
        for i, c in enumerate(cons):
            key = f"objective.constraints[{i}]"
            if not isinstance(c, dict) or set(c) - {"term", "sense", "relative", "bound"} or "term" not in c:
                raise InputError(path, key, "{term, sense, relative | bound}", c)
            if c["term"] not in TERMS:
                raise InputError(path, f"{key}.term", f"one of {TERMS}", c["term"])
            if c.get("sense", "ge") not in ("ge", "le"):
                raise InputError(path, f"{key}.sense", "'ge' or 'le'", c.get("sense"))
            if ("relative" in c) == ("bound" in c):
                raise InputError(path, key, "exactly one of 'relative' (× the start's value) or 'bound'", c)
        cfg.constraints = cons
    op = data.get("optimizer", {})
    if "iterations" in op:
        cfg.iterations = int(_num(path, "optimizer.iterations", op["iterations"], integer=True))
    if "batch" in op:
        cfg.batch = int(_num(path, "optimizer.batch", op["batch"], integer=True, positive=True))
    if "seed" in op:
        cfg.seed = int(_num(path, "optimizer.seed", op["seed"], integer=True))
    from .gradient import GRADIENT_MODES
    from .optimize import OPTIMIZERS, PARAMETRISATIONS, RESULTS, SCHEDULES

    for k, allowed in (("parametrisation", PARAMETRISATIONS), ("schedule", SCHEDULES),
                       ("variance_reduction", ("none", "sag", "saga")), ("optimizer", OPTIMIZERS),
                       ("result", RESULTS), ("gradient", GRADIENT_MODES)):
        if k in op:
            if op[k] not in allowed:
                raise InputError(path, f"optimizer.{k}", f"one of {allowed}", op[k])
            setattr(cfg, k, op[k])
    if "final_lr" in op:
        cfg.final_lr = float(_num(path, "optimizer.final_lr", op["final_lr"], positive=True))
        if cfg.final_lr > 1.0:
            raise InputError(path, "optimizer.final_lr", "a fraction of the rate in (0, 1]", cfg.final_lr)
    if "average" in op:
        cfg.average = float(_num(path, "optimizer.average", op["average"]))
        if not 0.0 <= cfg.average < 1.0:
            raise InputError(path, "optimizer.average", "an EMA decay in [0, 1) (0: no averaging)", cfg.average)
    for k in ("learning_rate", "bounds"):
        if k in op:
            if not isinstance(op[k], dict):
                raise InputError(path, f"optimizer.{k}", "a table label = value", op[k])
            for lb in op[k]:
                if lb not in ("pitch", "torque", "design"):
                    raise InputError(path, f"optimizer.{k}.{lb}", "labels 'pitch', 'torque', 'design'", lb)
            setattr(cfg, k, op[k])
    return cfg


def _getter(name: str):
    parts = name.split(".")

    def get(plant):
        obj = plant
        for p in parts:
            obj = getattr(obj, p)
        return obj

    return get


def run_config(cfg: TuneConfig, *, progress=print) -> dict:
    """Run a tuning described by ``cfg``; writes log.jsonl, convergence.png and result.json."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import harpy_jax as hj
    from ..sim.simulate import build, with_sections
    from .cases import appendix_d_controller, turbulent_cases
    from .objective import Constraint, ObjectiveSpec, evaluate_terms
    from .optimize import plot_convergence, to_host, tune
    from .plant import Plant

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    tb = hj.load_turbine(cfg.turbine)
    if cfg.n_sections:
        tb = with_sections(tb, cfg.n_sections)
    case = hj.thesis_case("1.4", duration=cfg.duration, dt=cfg.dt, flexible=cfg.flexible,
                          rotor_speed=float(tb.controller.rated_rotor_speed))
    model, _ = build(tb, case)
    plant = Plant.make(model, appendix_d_controller(tb), rebuild_structure=any(
        n in ("design.stiffness_scale", "design.mass_scale") for n in cfg.params))
    getters = [_getter(n) for n in cfg.params]
    where = lambda p: tuple(g(p) for g in getters)  # noqa: E731
    kw = dict(duration=cfg.duration, dt=cfg.dt, spinup=cfg.spinup, i_ref=cfg.i_ref, ny=cfg.ny, nz=cfg.ny,
              checkpoint=cfg.checkpoint, segment=cfg.segment or None)
    sp = lambda seeds: [cfg.speeds[i % len(cfg.speeds)] for i in range(len(seeds))]  # noqa: E731
    train = turbulent_cases(tb, sp(cfg.train_seeds), cfg.train_seeds, **kw)
    held = turbulent_cases(tb, sp(cfg.heldout_seeds), cfg.heldout_seeds, **kw) if cfg.heldout_seeds else None
    progress(f"harpy tune {cfg.name}: {len(cfg.train_seeds)} training, {len(cfg.heldout_seeds)} held-out seeds")
    base = to_host(jax.jit(evaluate_terms)(plant, train))
    scales = {k: abs(base[k]) or 1.0 for k in cfg.weights} if cfg.normalise else {}
    cons = tuple(Constraint(c["term"], float(c["bound"]) if "bound" in c else float(c["relative"]) * base[c["term"]],
                            c.get("sense", "ge")) for c in cfg.constraints)
    spec = ObjectiveSpec(weights=cfg.weights, scales=scales, constraints=cons, method=cfg.method, rho=cfg.rho)
    res = tune(plant, where, spec, train, heldout=held, iterations=cfg.iterations, batch=cfg.batch,
               learning_rates=cfg.learning_rate, bounds={k: tuple(v) for k, v in cfg.bounds.items()},
               seed=cfg.seed, eval_every=max(1, cfg.iterations // 4), parametrisation=cfg.parametrisation,
               schedule=cfg.schedule, final_lr=cfg.final_lr, log=out / "log.jsonl",
               variance_reduction=None if cfg.variance_reduction == "none" else cfg.variance_reduction,
               average=cfg.average, optimizer=cfg.optimizer, result=cfg.result, gradient=cfg.gradient,
               callback=lambda e: progress(f"  iteration {e['iteration']:3d}: objective {e['objective']:.6g}"))
    plot_convergence(res.history, out / "convergence.png", title=cfg.name, evaluations=res.evaluations)
    result = {
        "name": cfg.name, "params": {n: float(v) for n, v in zip(cfg.params, where(res.plant))},
        "start_params": {n: float(v) for n, v in zip(cfg.params, where(plant))},
        "training_start_terms": base, "evaluations": res.evaluations, "simulations": res.n_simulations,
        "monitor_simulations": res.n_monitor_simulations, "gradient": res.gradient,
        "heldout_start": res.heldout_start, "heldout_tuned": res.heldout_best,
    }
    if held is not None:
        result["heldout_objective_start"] = float(spec.combine(res.heldout_start)[0])
        result["heldout_objective_tuned"] = float(spec.combine(res.heldout_best)[0])
    (out / "result.json").write_text(json.dumps(result, indent=1))
    return result
