"""rl-zoo3 as a client: the shipped agents/zoo/<algo>_reach.yml trains with ``rl_zoo3.train`` (the
env registered through ``--gym-packages cobot7_env``) and replays with ``rl_zoo3.enjoy`` from the
zoo's log layout. Needs the ``zoo`` extra (``pip install -c constraints.txt -e .[zoo]``)."""
from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("rl_zoo3", reason="rl-zoo3 not installed (the zoo extra: pip install -e .[zoo])")

from cobot7_agents import config  # noqa: E402

#: A few hundred steps: one full 200-step episode before the first update (HER samples finished
#: episodes), then ~100 gradient steps through the GoalErrorExtractor.
STEPS = 300
SMALL = ["learning_starts:210", "batch_size:32", "buffer_size:1000"]


def zoo(module: str, algo: str, env_id: str, *args: str, cwd) -> str:
    """``python -m rl_zoo3.<module>`` (train or enjoy) as a user runs it; its stdout."""
    cmd = [sys.executable, "-m", f"rl_zoo3.{module}", "--algo", algo, "--env", env_id,
           "--gym-packages", "cobot7_env", "--num-threads", "1", "--seed", "0", *args]
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc.stdout


def test_zoo_policy_kwargs_evaluate_in_the_zoos_namespace():
    from rl_zoo3 import exp_manager

    from cobot7_agents.extractors import GoalErrorExtractor

    for algo, env_id in config.ZOO_RECIPES:
        table = config.read_yaml(config.zoo_path(algo, env_id))
        entry = table[env_id]
        kwargs = eval(entry["policy_kwargs"], vars(exp_manager))
        assert kwargs["features_extractor_class"] is GoalErrorExtractor
        assert eval(entry["replay_buffer_class"], vars(exp_manager)).__name__ == "HerReplayBuffer"
        assert "checkpoint_freq" not in entry


@pytest.mark.timeout(600)
@pytest.mark.parametrize("algo, env_id", config.ZOO_RECIPES)
@pytest.mark.slow  # trains
def test_zoo_trains_and_enjoys_the_shipped_reach_recipe(algo, env_id, tmp_path):
    logs = tmp_path / "logs"
    out = zoo("train", algo, env_id, "-conf", str(config.zoo_path(algo, env_id)), "-f", str(logs), "-n", str(STEPS),
              "--eval-freq", "-1", "-params", *SMALL, cwd=tmp_path)
    assert f"Overwriting n_timesteps with n={STEPS}" in out
    name = env_id.replace("/", "-")  # the zoo's EnvironmentName
    run = logs / algo / f"{name}_1"
    assert (run / f"{name}.zip").is_file() and (run / name / "config.yml").is_file()
    assert "is_success" in (run / "0.monitor.csv").read_text().splitlines()[1]  # monitor_kwargs

    import gymnasium as gym

    from cobot7_agents.extractors import GoalErrorExtractor

    cfg = config.resolve(algo, env_id)
    env = gym.make(env_id, **cfg["env_kwargs"])  # HER needs the env to load
    try:
        model = config.algo_class(algo).load(run / f"{name}.zip", env=env, device="cpu")
    finally:
        env.close()
    assert isinstance(model.actor.features_extractor, GoalErrorExtractor)
    assert model.num_timesteps == STEPS and model.gamma == cfg["gamma"]

    out = zoo("enjoy", algo, env_id, "-f", str(logs), "--no-render", "--deterministic", "-n", "250", cwd=tmp_path)
    assert f"Loading {run / name}.zip" in out and "Episode Length 200" in out and "Success rate:" in out
