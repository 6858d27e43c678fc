"""What the agents' test modules share: env IDs, the tiny training budgets, a run's record, the
synthetic sweep cells and experts of test_sweep_stats and test_sweep_report, and the untrained
models of test_actor and test_onnx_export."""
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
    "crossq": (REACH, "task", 1000, SMALL),  # on the flattened goal Dict (its recipe's env_wrapper)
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


# --- untrained models for test_actor and test_onnx_export (no training: made-up weights) ----------
REACH_KW = {"control": "task", "max_episode_steps": SHORT}
LINE_KW = {"control": "residual", "max_episode_steps": SHORT}
#: The exported cases: every algorithm, extractor, normalisation and output stage the export has.
ACTOR_CASES = ("SAC", "TD3", "TQC", "PPO", "CrossQ")


def made_up_vecnorm(env_id, kwargs, seed, clip_obs=2.0):
    """A frozen VecNormalize with made-up statistics (clip_obs small, so that clipping happens)."""
    import gymnasium as gym
    import numpy as np
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import cobot7_env.envs  # noqa: F401

    vn = VecNormalize(DummyVecEnv([lambda: gym.make(env_id, **kwargs)]), clip_obs=clip_obs, norm_reward=False)
    rng = np.random.default_rng(seed)
    for rms in (vn.obs_rms.values() if isinstance(vn.obs_rms, dict) else [vn.obs_rms]):
        rms.mean = rng.normal(0, 0.3, rms.mean.shape)
        rms.var = rng.uniform(0.01, 2.0, rms.var.shape)
    vn.training = False
    return vn


def untrained(algo, env_id, kwargs, bounds=None, flatten=False, **policy_kwargs):
    """An SB3 (or sb3-contrib) model of ``algo`` (its class name) on the env, seed 3, not trained;
    ``bounds`` (low, high): its actions rescaled to them (gymnasium's RescaleAction); ``flatten``:
    on its observation flattened (gymnasium's FlattenObservation)."""
    import gymnasium as gym
    import numpy as np
    import sb3_contrib
    import stable_baselines3 as sb3

    import cobot7_env.envs  # noqa: F401

    cls = getattr(sb3, algo, None) or getattr(sb3_contrib, algo)
    env = gym.make(env_id, **kwargs)
    if bounds is not None:
        env = gym.wrappers.RescaleAction(env, *(np.asarray(b, np.float32) for b in bounds))
    if flatten:
        env = gym.wrappers.FlattenObservation(env)
    policy = "MultiInputPolicy" if isinstance(env.observation_space, gym.spaces.Dict) else "MlpPolicy"
    extra = {"learning_starts": 0} if algo != "PPO" else {}
    return cls(policy, env, seed=3, device="cpu", policy_kwargs=policy_kwargs or None, **extra)


def actor_case(name):
    """(model, VecNormalize or None, env ID, env kwargs) of one of :data:`ACTOR_CASES`: SAC, TD3 and
    TQC on Reach with the goal-error extractor and a Dict VecNormalize (TD3's actions rescaled to
    bounds other than [-1, 1]); PPO on TrackLine with a Box
    VecNormalize and a last layer large enough that some means are clipped; CrossQ on TrackLine
    with BatchRenorm statistics other than the initial 0 and 1."""
    import torch

    if name in ("SAC", "TD3", "TQC"):
        from cobot7_agents.extractors import GoalErrorExtractor

        bounds = ([-2.0, -1, 0, -1, -1, 0.5], [0.5, 1, 3, 1, 1, 0.75]) if name == "TD3" else None  # not [-1, 1]
        model = untrained(name, REACH, REACH_KW, bounds, net_arch=[32, 32], features_extractor_class=GoalErrorExtractor,
                          features_extractor_kwargs={"error_scale": 0.02})
        return model, made_up_vecnorm(REACH, REACH_KW, 1), REACH, REACH_KW
    gen = torch.Generator().manual_seed(1)
    if name == "PPO":
        model = untrained("PPO", LINE, LINE_KW, net_arch=[32, 32], log_std_init=-1.0)
        with torch.no_grad():
            model.policy.action_net.weight.normal_(0.0, 0.1, generator=gen)
        return model, made_up_vecnorm(LINE, LINE_KW, 2), LINE, LINE_KW
    model = untrained("CrossQ", LINE, LINE_KW, net_arch=[32, 32])  # CrossQ has no MultiInputPolicy
    for m in model.policy.actor.modules():
        if type(m).__name__ == "BatchRenorm1d":
            m.ra_mean.copy_(torch.randn(m.num_features, generator=gen) * 0.5)
            m.ra_var.copy_(torch.rand(m.num_features, generator=gen) + 0.2)
            m.scale.data.copy_(torch.rand(m.num_features, generator=gen) + 0.5)
    model.policy.set_training_mode(False)
    return model, None, LINE, LINE_KW
