"""What the agents' test modules share: env IDs, the tiny training budgets, and a run's record."""
from __future__ import annotations

import json

REACH, LINE = "cobot7/Reach-v0", "cobot7/TrackLine-v0"
SHORT = 50  # max_episode_steps of the tiny training envs
# Tiny budgets per algorithm: (env, control, steps, hyperparameter overrides).
TINY = {
    "sac": (REACH, "task", 1000, {"learning_starts": 200, "buffer_size": 2000}),
    "td3": (REACH, "task", 1000, {"learning_starts": 200, "buffer_size": 2000}),
    "ppo": (LINE, "residual", 1024, {"n_steps": 256, "n_envs": 2, "batch_size": 128, "n_epochs": 2}),
}


def train_tiny(algo: str, out, **kwargs):
    from cobot7_agents.train import train

    env_id, control, steps, hp = TINY[algo]
    return train(algo, env_id, control=control, steps=steps, seed=0, out=out, progress_bar=False,
                 hyperparams=hp, env_kwargs={"max_episode_steps": SHORT}, checkpoint_freq=512,
                 log=lambda *_: None, **kwargs)


def run_record(run_dir) -> dict:
    """The record bench.find_runs makes of a run directory."""
    from cobot7_agents import runs

    return {"dir": run_dir, "name": run_dir.name, "cfg": runs.read_yaml(run_dir / "config.yaml"),
            "meta": json.loads((run_dir / "meta.json").read_text())}
