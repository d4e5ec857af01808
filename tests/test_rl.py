"""RL baseline: a short PPO training run and the evaluation table work (skipped without the
[rl] extra, stable-baselines3)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "train_schedule.py"


def _load():
    spec = importlib.util.spec_from_file_location("train_schedule", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_short_training_run(tmp_path, capsys):
    mod = _load()
    out = tmp_path / "rl"
    assert mod.main(["--timesteps", "256", "--n-envs", "2", "--eval-episodes", "2",
                     "--opt-stops", "", "--seed", "1", "--out", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    names = [r["policy"] for r in res["results"]]
    assert names[0] == "ppo" and "paper group 3" in names and "random" in names
    for r in res["results"]:
        assert r["episodes"] == 2
        assert 0.0 < r["elapsed_mean_s"] <= 300.0 + 1e-6
    assert (out / "comparison.png").stat().st_size > 1000
    assert (out / "ppo_policy.zip").exists()
    assert "paper group 3" in capsys.readouterr().out


def test_optimiser_baseline_reaches_target():
    mod = _load()
    env = mod.make_env(**mod.env_kwargs())
    pol, res = mod.optimiser_policy(env, 3, margin=0.8, seed=0)
    assert res.value <= 0.8 and res.total_time_s < 150.0
    row = mod.evaluate(env, pol, [5, 6])
    env.close()
    assert row["success_rate"] == 1.0
    # the optimised schedule reaches the target within about its own duration
    assert row["time_to_target_s"] <= res.total_time_s * 1.05
