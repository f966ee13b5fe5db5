"""``harpy validate thesis``: its options reach the cases, and the JSON keeps the cases already run
when a later one fails (the simulator is replaced by a stand-in: this checks the command, not the
physics, which tests/test_thesis_cases*.py and experiments/001 check)."""

from __future__ import annotations

import importlib
import json
from types import SimpleNamespace

import numpy as np
import pytest

from harpy_jax.cli import main

# the module (harpy_jax.sim re-exports the function of the same name)
sim = importlib.import_module("harpy_jax.sim.simulate")

_CHANNELS = ("cp", "thrust", "shaft_torque", "root_mx", "root_my", "root_mx_aero", "root_my_aero",
             "tip_flap", "tip_edge", "yaw_moment")


def test_validate_passes_its_options_and_keeps_finished_cases(tmp_path, monkeypatch):
    seen = []

    def stand_in(turbine, case, progress=False):
        seen.append(case)
        if len(seen) == 3:
            raise RuntimeError("the third case failed")
        n = 500
        cp = 0.4841 * (1.0 + 0.01 * len(seen))  # case 1.0: +1 %, case 1.1: +2 % against 0.4841
        ch = {k: np.full((n,), cp if k == "cp" else 1.0) for k in _CHANNELS}
        return SimpleNamespace(channels=ch, case=case, time=np.arange(n) * case.dt, wall_s=0.0, compile_s=0.0)

    monkeypatch.setattr(sim, "simulate", stand_in)
    out = tmp_path / "validate.json"
    with pytest.raises(RuntimeError, match="third case"):
        main(["validate", "thesis", "--json", str(out), "--duration", "2", "--induction", "hawc2",
              "--inflow-model", "grid"])
    assert [c.inflow_model for c in seen] == ["grid"] * 3
    assert [c.induction for c in seen] == ["hawc2"] * 3
    res = json.loads(out.read_text())
    assert list(res) == ["1.0", "1.1"]  # written after each case, before the failure propagated
    assert res["1.0"]["cp_diff_hawc2_pct"] == pytest.approx(1.0, rel=1e-9)
    assert res["1.1"]["cp"] == pytest.approx(0.4841 * 1.02, rel=1e-12)
    assert res["1.0"]["inflow_model"] == "grid" and res["1.0"]["induction"] == "hawc2"
