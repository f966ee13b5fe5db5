"""experiments/005: how the gradient method is compared with Nelder–Mead (``matching``), and the
assumption the equal-budget comparison rests on — a Nelder–Mead run cut after k evaluations is the
run that a budget of k evaluations gives."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

ROOT = Path(__file__).resolve().parents[1]


def _experiment_005():
    path = ROOT / "experiments" / "005_tune_pitch_controller.py"
    spec = importlib.util.spec_from_file_location("exp005", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _nm_history(fun, x0, step, maxfev):
    hist = []

    def f(x):
        hist.append((len(hist) + 1, float(fun(x)), list(np.asarray(x, float))))
        return hist[-1][1]

    simplex = np.vstack([x0, x0 + step * np.eye(len(x0))])
    minimize(f, x0, method="Nelder-Mead",
             options={"maxfev": maxfev, "initial_simplex": simplex, "xatol": 1e-4, "fatol": 1e-6})
    return hist[:maxfev]


@pytest.mark.parametrize("k", [5, 7, 12])
def test_nelder_mead_cut_after_k_evaluations_is_the_run_given_k(k):
    """scipy's Nelder–Mead evaluates the same points whatever ``maxfev`` is (it only stops the
    run), so the first k evaluations of a long run are a run with a budget of k: what experiment
    005's equal-budget figure takes from its one long run. Checked on a curved 4-D valley with a
    flat direction (as 005's torque gain is above rated)."""

    def fun(x):
        return (x[0] - 1.3) ** 2 + 10.0 * (x[1] - x[0] ** 2) ** 2 + 0.5 * (x[2] - 0.4) ** 2 + 0.0 * x[3]

    x0 = np.ones(4)
    long = _nm_history(fun, x0, 0.3, 60)
    short = _nm_history(fun, x0, 0.3, k)
    assert len(long) == 60 and len(short) == k
    assert short == long[:k]


def test_matching_targets_and_counts():
    """``matching``: the best run is the target (over the whole runs, or over each run's first
    ``budget_evals`` evaluations), and the gradient method's count is its first monitored iterate
    at or below that target."""
    mod = _experiment_005()
    # (method simulations, with the monitor's, full objective) at monitored iterates
    traj = [(1, 9, 3.0), (3, 19, 2.75), (4, 24, 2.65), (5, 29, 2.29), (7, 39, 2.30), (29, 149, 2.234), (61, 309, 2.2329)]
    runs = [
        {"step": 0.0, "history": [(1, 3.0, [1.0]), (2, 2.7, [1.1]), (3, 2.6, [1.2]), (4, 2.40, [1.3])]},
        {"step": 0.3, "history": [(1, 3.0, [1.0]), (2, 2.8, [1.3]), (3, 2.5, [1.6]), (4, 2.2277, [1.9])]},
    ]
    whole = mod.matching(traj, runs, n_train=8)
    assert whole["step"] == 0.3 and whole["best"] == 2.2277 and whole["best_x"] == [1.9]
    assert whole["evaluations"] == 4 and whole["gradient_free"] == 32
    assert whole["gradient_to_match"] is None and whole["ratio"] is None  # 2.2329 > 2.2277
    cut = mod.matching(traj, runs, n_train=8, budget_evals=3)
    assert cut["step"] == 0.3 and cut["best"] == 2.5 and cut["gradient_free"] == 24
    assert cut["gradient_to_match"] == 5 and cut["gradient_to_match_with_monitor"] == 29
    assert cut["ratio"] == pytest.approx(5 / 24) and cut["ratio_with_monitor"] == pytest.approx(29 / 24)
    # a budget of 2 evaluations: run 0.0's 2.7 beats run 0.3's 2.8; reached at 4 simulations
    two = mod.matching(traj, runs, n_train=8, budget_evals=2)
    assert two["step"] == 0.0 and two["best"] == 2.7 and two["gradient_free"] == 16
    assert two["gradient_to_match"] == 4 and two["gradient_to_match_with_monitor"] == 24


def test_committed_005_result_is_consistent():
    """The committed 005 JSON: its comparison figures follow from its own trajectories by
    ``matching`` (whole runs, and the runs given the gradient method's budget)."""
    mod = _experiment_005()
    d = json.loads((ROOT / "experiments" / "results" / "005_tune_pitch_controller.json").read_text())
    train = len(d["config"]["train_seeds"])
    traj = [tuple(t) for t in d["training"]["gradient"]]
    runs = [{"step": float(step), "history": [(s // train, v, [0.0]) for s, v in hist]}
            for step, hist in d["training"]["gradient_free"].items()]
    sim = d["simulations"]
    whole = mod.matching(traj, runs, train)
    assert whole["best"] == d["training"]["nelder_mead_best"] and whole["gradient_free"] == sim["gradient_free"]
    assert whole["gradient_to_match"] == sim["gradient_to_match"]
    eq = sim["equal_budget"]
    cut = mod.matching(traj, runs, train, budget_evals=sim["gradient_total"] // train)
    assert eq["gradient_budget"] == sim["gradient_total"]
    for key in ("best", "gradient_free", "gradient_to_match", "gradient_to_match_with_monitor", "ratio"):
        assert cut[key] == eq[key], key
    assert d["acceptance"]["gradient_within_fifth_equal_budget"] == (eq["ratio"] is not None and eq["ratio"] <= 0.2)
