"""The agents (issue 7): every algorithm's train/save/load/evaluate round trip, resume from a
checkpoint, the benchmark's columns and determinism, behaviour cloning and the SAC warm start.

Round trips, not learning claims: the budgets are ~1k steps on short episodes, so the whole file
takes a minute or two on two cores. The learning results are in docs/AGENTS.md.
"""
from __future__ import annotations

import argparse
import csv
import json
import math

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from cobot7_agents import ALGOS, bench, config, imitation, runs  # noqa: E402
from cobot7_agents.train import train  # noqa: E402

REACH, LINE = "cobot7/Reach-v0", "cobot7/TrackLine-v0"
SHORT = 50  # max_episode_steps of the tiny training envs
# Tiny budgets per algorithm: (env, control, steps, hyperparameter overrides).
TINY = {
    "sac": (REACH, "task", 1000, {"learning_starts": 200, "buffer_size": 2000}),
    "td3": (REACH, "task", 1000, {"learning_starts": 200, "buffer_size": 2000}),
    "ppo": (LINE, "residual", 1024, {"n_steps": 256, "n_envs": 2, "batch_size": 128, "n_epochs": 2}),
}


def _train_tiny(algo: str, out, **kwargs):
    env_id, control, steps, hp = TINY[algo]
    return train(algo, env_id, control=control, steps=steps, seed=0, out=out, progress_bar=False,
                 hyperparams=hp, env_kwargs={"max_episode_steps": SHORT}, checkpoint_freq=512,
                 log=lambda *_: None, **kwargs)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One tiny run per algorithm, in one runs/ directory (shared by the round-trip and bench tests)."""
    root = tmp_path_factory.mktemp("runs")
    return root, {algo: _train_tiny(algo, root / f"{algo}_tiny") for algo in ALGOS}


@pytest.mark.parametrize("algo", ALGOS)
def test_train_round_trip_saves_loads_evaluates(trained, algo):
    _, dirs = trained
    run_dir = dirs[algo]
    for name in ("model.zip", "config.yaml", "meta.json", "learning_curve.png"):
        assert (run_dir / name).is_file(), name
    assert runs.monitor_files(run_dir)
    meta = json.loads((run_dir / "meta.json").read_text())
    cfg = runs.read_yaml(run_dir / "config.yaml")
    env_id, control, steps, _ = TINY[algo]
    assert meta["finished"] and meta["steps"] == steps
    assert meta["cobot7_env_version"] and meta["git_commit"]
    assert cfg["algo"] == algo and cfg["env_id"] == env_id and cfg["env_kwargs"]["control"] == control
    assert (run_dir / "vecnormalize.pkl").exists() == bool(cfg["normalize"])
    latest = runs.latest_checkpoint(run_dir)
    assert latest is not None and latest["model"].is_file() and latest["steps"] <= steps
    if algo != "ppo":
        assert latest["replay_buffer"].is_file()
    run = {"dir": run_dir, "name": run_dir.name, "cfg": cfg, "meta": meta}
    predict = bench.load_agent(run)
    m = bench.evaluate(env_id, bench.interface_kwargs(cfg["env_kwargs"]), lambda env: predict, 1, 0,
                       max_episode_steps=20)
    assert m["episodes"] == 1 and math.isfinite(m["pos_err_mean_m"]) and math.isfinite(m["return_mean"])


def test_config_her_for_reach_and_vecnormalize_for_ppo():
    for algo in ("sac", "td3"):
        cfg = config.resolve(algo, REACH)
        assert cfg["replay_buffer_class"] == "HerReplayBuffer" and cfg["env_kwargs"]["control"] == "task"
    assert config.resolve("ppo", LINE)["normalize"]
    residual = config.resolve("sac", LINE, control="residual")
    assert residual["env_kwargs"]["residual_fraction"] == 0.25
    assert "residual_fraction" not in config.resolve("sac", LINE, control="torque")["env_kwargs"]
    assert config.parse_pairs(["a=1", "b.c=[64, 64]", "d=x"]) == {"a": 1, "b": {"c": [64, 64]}, "d": "x"}


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("env_id", ("cobot7/Reach-v0", "cobot7/TrackLine-v0", "cobot7/TrackCircle-v0",
                                    "cobot7/TrackRandom-v0"))
def test_config_resolve_every_file(algo, env_id):
    cfg = config.resolve(algo, env_id)
    assert cfg["n_timesteps"] > 0 and cfg["policy"] in ("MlpPolicy", "MultiInputPolicy")


class _Interrupt(Exception):
    pass


def _interrupt_at(steps: int):
    from stable_baselines3.common.callbacks import BaseCallback

    class Stop(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= steps:
                raise _Interrupt
            return True

    return Stop()


def test_train_resume_continues_from_checkpoint(tmp_path):
    out = tmp_path / "sac_resume"
    kwargs = dict(control="residual", steps=1000, seed=1, out=out, progress_bar=False,
                  hyperparams={"learning_starts": 100, "buffer_size": 2000, "policy_kwargs": {"net_arch": [32, 32]}},
                  env_kwargs={"max_episode_steps": SHORT}, checkpoint_freq=400, log=lambda *_: None)
    with pytest.raises(_Interrupt):
        train("sac", LINE, callbacks=[_interrupt_at(900)], **kwargs)
    latest = runs.latest_checkpoint(out)
    assert latest["steps"] == 800 and latest["vecnormalize"].is_file()
    assert not (out / "model.zip").exists()
    with pytest.raises(FileExistsError):
        train("sac", LINE, **kwargs)  # no silent restart over an existing run
    train("sac", LINE, resume=True, **kwargs)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["finished"] and meta["steps"] == 1000
    assert [(s["start_step"], s["end_step"]) for s in meta["segments"]] == [(0, 900), (800, 1000)]
    # the learning curve holds no episode twice: the replayed stretch after 800 was cut
    steps, _, _ = runs.load_curve(out)
    assert steps[-1] <= 1000 and np.all(np.diff(steps) > 0)
    from stable_baselines3 import SAC

    model = SAC.load(str(out / "model.zip"), device="cpu")
    assert model.num_timesteps == 1000
    model.load_replay_buffer(str(latest["replay_buffer"]))
    assert model.replay_buffer.size() == 800  # the buffer came back with the checkpoint
    # a finished run saved a last checkpoint: --resume with a larger budget extends it exactly
    train("sac", LINE, resume=True, **{**kwargs, "steps": 1100})
    meta = json.loads((out / "meta.json").read_text())
    assert meta["segments"][-1]["start_step"] == 1000 and meta["steps"] == 1100 and meta["finished"]


def test_bench_writes_every_column_and_is_deterministic(trained, tmp_path):
    root, _ = trained
    kwargs = dict(runs_dir=root, episodes=1, seed=5, max_episode_steps=20, log=lambda *_: None)
    rows = bench.run_bench(out=tmp_path / "a", **kwargs)
    # per plant: expert + sac + td3 on Reach, expert + ppo on TrackLine residual
    assert len(rows) == 2 * (3 + 2)
    with open(tmp_path / "a" / "bench.csv") as fh:
        table = list(csv.DictReader(fh))
    assert tuple(table[0].keys()) == bench.COLUMNS and len(table) == len(rows)
    for row in table:
        assert all(row[k] != "" for k in bench.COLUMNS)
    assert {r["plant"] for r in table} == {"nominal", "mismatch"}
    assert {r["policy"] for r in table} == {"expert", "sac_tiny", "td3_tiny", "ppo_tiny"}
    md = (tmp_path / "a" / "bench.md").read_text()
    assert md.count("\n| ") == len(rows) + 1 and "torque RMS" in md and "train steps" in md
    short = (tmp_path / "a" / "bench_short.md").read_text().splitlines()[-len(rows) - 2:]
    assert short[0].count("|") == len(bench.SHORT_COLUMNS) + 1 and "final pos err (m)" in short[0]
    assert [line.split(" | ")[0] for line in short[2:]] == ["| " + r["policy"] for r in rows]
    data = json.loads((tmp_path / "a" / "bench.json").read_text())
    assert all(len(r["series"]["time_s"]) == 20 for r in data["rows"])
    for name in ("learning_curves.png", "error_vs_time_Reach-v0_task_nominal.png",
                 "error_vs_time_TrackLine-v0_residual_mismatch.png", "bench_meta.json"):
        assert (tmp_path / "a" / name).is_file(), name
    bench.run_bench(out=tmp_path / "b", **kwargs)
    for name in ("bench.csv", "bench.md", "bench_short.md", "bench.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


@pytest.mark.parametrize("env_id", (REACH, LINE))
def test_bench_evaluate_expert_deterministic_under_seed(env_id):
    # motor-torque noise and random goals (Reach) make the seed matter (the task-mode expert reads
    # the commanded pose, not the observation, so observation noise would not)
    kwargs = {"control": "task", "torque_noise_std": 0.005}
    first = bench.evaluate(env_id, kwargs, bench.expert_predict, 2, 3, max_episode_steps=30)
    again = bench.evaluate(env_id, kwargs, bench.expert_predict, 2, 3, max_episode_steps=30)
    other = bench.evaluate(env_id, kwargs, bench.expert_predict, 2, 4, max_episode_steps=30)
    assert first == again
    assert first["pos_err_mean_m"] != other["pos_err_mean_m"]


def test_bc_trains_on_a_recording_and_loads_as_sb3_policy(tmp_path):
    from stable_baselines3 import SAC
    from stable_baselines3.sac.policies import MultiInputPolicy

    from cobot7_env.envs.expert import record_expert_episodes

    npz = tmp_path / "expert.npz"
    record_expert_episodes(REACH, npz, n_episodes=2, seed=0, control="task", max_episode_steps=30)
    log = []
    out = imitation.train_bc(REACH, control="task", out=tmp_path / "bc", data=npz, epochs=20,
                             hyperparams={"policy_kwargs": {"net_arch": [32, 32]}}, log=log.append)
    loss = [float(line.split(",")[1]) for line in (out / "bc_loss.csv").read_text().splitlines()[1:]]
    assert len(loss) == 20 and loss[-1] < loss[0]
    model, vecnorm = imitation.load_policy(out)
    assert isinstance(model, SAC) and vecnorm is not None
    policy = MultiInputPolicy.load(str(out / "policy.zip"), device="cpu")
    data = imitation.load_npz(npz)
    obs = vecnorm.normalize_obs({k: v[:5] for k, v in data["observations"].items()})
    a_model, _ = model.predict(obs, deterministic=True)
    a_policy, _ = policy.predict(obs, deterministic=True)
    assert a_model.shape == (5, 6) and np.allclose(a_model, a_policy)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["algo"] == "bc" and meta["steps"] == 60
    run = {"dir": out, "name": out.name, "cfg": runs.read_yaml(out / "config.yaml"), "meta": meta}
    m = bench.evaluate(REACH, {"control": "task"}, lambda env: bench.load_agent(run), 1, 0, max_episode_steps=10)
    assert m["episodes"] == 1


def test_bc_dart_recording_and_sac_warm_start(tmp_path):
    import torch
    from stable_baselines3 import SAC

    bc = imitation.train_bc(LINE, control="task", out=tmp_path / "bc", episodes=2, epochs=2,
                            env_kwargs={"max_episode_steps": 20}, log=lambda *_: None)
    data = np.load(bc / "expert_data.npz")
    assert data["actions"].shape == (40, 6) and data["noise_std"].tolist() == [0.0, 0.1]
    # learning_starts > steps: no gradient step, so the saved actor is the clone's
    sac = train("sac", LINE, control="task", steps=30, seed=0, out=tmp_path / "sac", progress_bar=False,
                hyperparams={"learning_starts": 1000, "buffer_size": 100},
                env_kwargs={"max_episode_steps": 20}, init_actor=bc / "model.zip", log=lambda *_: None)
    a = SAC.load(str(bc / "model.zip"), device="cpu").actor.state_dict()
    b = SAC.load(str(sac / "model.zip"), device="cpu").actor.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    def train_small(out):  # an actor of another net_arch than the clone's
        train("sac", LINE, control="task", steps=30, seed=0, out=out, progress_bar=False,
              hyperparams={"learning_starts": 1000, "buffer_size": 100, "policy_kwargs": {"net_arch": [8]}},
              env_kwargs={"max_episode_steps": 20}, init_actor=bc / "model.zip", log=lambda *_: None)

    with pytest.raises(ValueError, match="does not fit this run's policy"):
        train_small(tmp_path / "sac_small")
    assert not (tmp_path / "sac_small").exists()  # the run that never started left nothing behind
    mine = tmp_path / "mine"  # a directory the user made: only the run's own files go
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(ValueError, match="does not fit this run's policy"):
        train_small(mine)
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


def test_cli_registers_train_bc_bench():
    from cobot7_agents.cli import add_commands

    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["train", "--algo", "sac", "--env", REACH, "--steps", "10", "--resume",
                              "--tensorboard", "--hyperparams", "gamma=0.9"])
    assert args.algo == "sac" and args.steps == 10 and args.resume and args.tensorboard
    assert parser.parse_args(["bench", "--out", "x", "--episodes", "3"]).episodes == 3
    assert parser.parse_args(["bc", "--env", LINE, "--epochs", "4"]).epochs == 4


def test_cli_bad_input_is_one_line_error(tmp_path, capsys, monkeypatch):
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    missing = tmp_path / "nope" / "model.zip"
    out = tmp_path / "run"
    assert main(["train", "--algo", "sac", "--env", LINE, "--steps", "10", "--out", str(out),
                 "--init-actor", str(missing), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cobot7 train: error: --init-actor") and str(missing) in err
    assert "Traceback" not in err and not out.exists()
    assert main(["train", "--algo", "sac", "--env", LINE, "--hyperparams", "gamma"]) == 2
    assert "expected key=value, got 'gamma'" in capsys.readouterr().err


def test_atomic_path_leaves_no_partial_file(tmp_path):
    target = tmp_path / "model.zip"
    with pytest.raises(RuntimeError):
        with runs.atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError
    assert not target.exists() and list(tmp_path.iterdir()) == []


def test_goal_error_extractor_appends_scaled_goal_error():
    import gymnasium as gym
    import torch as th

    from cobot7_agents.extractors import GoalErrorExtractor

    env = gym.make(REACH, control="task")
    try:
        space = env.observation_space
        obs = [env.reset(seed=s)[0] for s in (0, 1)]
    finally:
        env.close()
    ext = GoalErrorExtractor(space, error_scale=0.01)
    batch = {k: th.as_tensor(np.stack([o[k] for o in obs])) for k in space.spaces}
    out = ext(batch).numpy()
    n_obs = space["observation"].shape[0]
    assert out.shape == (2, ext.features_dim) and ext.features_dim == 3 + 3 + n_obs + 3
    for row, o in zip(out, obs):
        np.testing.assert_allclose(row[:6], np.concatenate([o["achieved_goal"], o["desired_goal"]]))
        np.testing.assert_allclose(row[6:6 + n_obs], o["observation"])
        # HER relabels desired_goal: the error feature must be recomputed from it, not stored
        np.testing.assert_allclose(row[-3:], (o["desired_goal"] - o["achieved_goal"]) / 0.01, rtol=1e-5)
    assert np.linalg.norm(out[0, -3:]) > 1.0  # goals are >= 5 cm away: several error scales
    with pytest.raises(ValueError, match="missing"):
        GoalErrorExtractor(gym.spaces.Dict({"observation": space["observation"]}))
    with pytest.raises(ValueError, match="error_scale"):
        GoalErrorExtractor(space, error_scale=0.0)


def test_config_resolves_features_extractor_by_name():
    from cobot7_agents.extractors import GoalErrorExtractor

    cfg = config.resolve("sac", REACH, hyperparams={"policy_kwargs": {"features_extractor_class": "GoalErrorExtractor"}})
    assert config.algo_kwargs(cfg, None)["policy_kwargs"]["features_extractor_class"] is GoalErrorExtractor
    bad = config.resolve("sac", REACH, hyperparams={"policy_kwargs": {"features_extractor_class": "Nope"}})
    with pytest.raises(ValueError, match="unknown features_extractor_class 'Nope'"):
        config.algo_kwargs(bad, None)
    # null restores SB3's default extractor (the no-extractor ablation in docs/AGENTS.md)
    off = config.resolve("sac", REACH, hyperparams=config.parse_pairs(
        ["policy_kwargs.features_extractor_class=null", "policy_kwargs.features_extractor_kwargs=null"]))
    kwargs = config.algo_kwargs(off, None)["policy_kwargs"]
    assert "features_extractor_class" not in kwargs and "features_extractor_kwargs" not in kwargs
    assert kwargs["net_arch"] == [64, 64]
