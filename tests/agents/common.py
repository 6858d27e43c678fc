"""What the agents' test modules share: env IDs, the tiny training budgets, a run's record, and the
synthetic sweep cells and experts of test_sweep_stats and test_sweep_report."""
from __future__ import annotations

import json

REACH, LINE = "cobot7/Reach-v0", "cobot7/TrackLine-v0"
SHORT = 50  # max_episode_steps of the tiny training envs
#: The off-policy runs' small networks and batches: the tests need trained runs, not good ones.
SMALL = {"learning_starts": 200, "buffer_size": 2000, "batch_size": 64, "train_freq": 2,
         "policy_kwargs": {"net_arch": [32, 32]}}
# Tiny budgets per algorithm: (env, control, steps, hyperparameter overrides).
TINY = {
    "sac": (REACH, "task", 1000, SMALL),
    "td3": (REACH, "task", 1000, SMALL),
    "tqc": (REACH, "task", 1000, SMALL),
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


FAST = {"reps": 300, "band_reps": 100}


def _eps(err, success=True, seeds=range(4)):
    """Episodes with RMS error err * (1 + seed / 10) and final error half that."""
    return [{"seed": s, "success": success, "pos_err_rms_m": err * (1 + s / 10),
             "pos_err_final_m": err * (1 + s / 10) / 2, "return": -1.0} for s in seeds]


def _cell(root, name, algo, seed, err, env=REACH, mismatch=False, success=True, seeds=range(4),
          checkpoints=((100, 10.0), (200, 2.0)), **config):
    cfg = {"algo": algo, "env": env, "control": "task", "mismatch": mismatch, "seed": seed, "steps": 200, **config}
    res = {"config": cfg, "final": {"episodes": _eps(err, success, seeds)},
           "checkpoints": [{"steps": st, "episodes": _eps(err * f, success, seeds)} for st, f in checkpoints]}
    (root / name).mkdir(parents=True)
    (root / name / "result.json").write_text(json.dumps(res))


def _expert(root, *entries):
    (root / "expert.json").write_text(json.dumps({"experts": [
        {"config": {"env": env, "control": "task", "mismatch": mm}, "episodes": _eps(err, True, range(6))}
        for env, mm, err in entries]}))
