"""cobot7_agents.wrappers: a config's env_wrapper (gymnasium's FlattenObservation, the only one),
and a model trained inside it scored on the unwrapped env by everything that runs a saved model."""
from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from cobot7_env.errors import Cobot7ValueError  # noqa: E402

from cobot7_agents import wrappers  # noqa: E402

from .common import REACH, REACH_KW  # noqa: E402


@pytest.mark.parametrize("value", ["gymnasium.wrappers.TimeAwareObservation", "FlattenObservation", 1, ["x"]])
def test_any_other_wrapper_is_refused_naming_the_one_there_is(value):
    with pytest.raises(Cobot7ValueError, match=r"^env_wrapper: expected gymnasium\.wrappers\.FlattenObservation .*got " + re.escape(repr(value)) + "$"):
        wrappers.check_env_wrapper(value)
    from cobot7_agents import config

    cfg = config.resolve("crossq", REACH, hyperparams={"env_wrapper": value})
    with pytest.raises(Cobot7ValueError, match="^env_wrapper: expected"):
        config.algo_kwargs(cfg, None)  # before anything is built


FLAT = {"env_wrapper": wrappers.FLATTEN, "policy_kwargs": {"features_extractor_class": "FlatGoalErrorExtractor"}}


@pytest.mark.parametrize("algo, env_id, hyperparams, match", [
    ("crossq", REACH, {"env_wrapper": None}, r"^policy MlpPolicy: cobot7/Reach-v0's observation is a Dict \(achieved_goal, "
     r"desired_goal, observation\), which MlpPolicy cannot take; CrossQ takes no Dict observation: expected env_wrapper "
     r"gymnasium\.wrappers\.FlattenObservation"),
    ("sac", REACH, {"policy": "MlpPolicy"}, r"which MlpPolicy cannot take; expected policy MultiInputPolicy$"),
    ("sac", REACH, {"env_wrapper": wrappers.FLATTEN},
     r"HER \(replay_buffer_class HerReplayBuffer\) relabels the goal Dict, which the wrapper flattens$"),
    ("sac", REACH, {"env_wrapper": wrappers.FLATTEN, "replay_buffer_class": None},
     r"the observation is one vector; expected policy MlpPolicy, got MultiInputPolicy$"),
    ("crossq", REACH, {"policy_kwargs": {"features_extractor_class": "GoalErrorExtractor"}},
     r"^env_wrapper gymnasium\.wrappers\.FlattenObservation: features_extractor_class GoalErrorExtractor takes the goal Dict"),
    ("crossq", REACH, {"policy_kwargs": {"features_extractor_kwargs": {"goal_size": 2}}},
     r"^features_extractor_kwargs\.goal_size: expected 3 \(the size of cobot7/Reach-v0's achieved_goal and "
     r"desired_goal: \[3, 3\]\), got 2$"),
    ("sac", REACH, {"replay_buffer_class": None, "policy_kwargs": {"features_extractor_class": "FlatGoalErrorExtractor"}},
     r"^features_extractor_class FlatGoalErrorExtractor: it reads the goal Dict flattened; expected env_wrapper "
     r"gymnasium\.wrappers\.FlattenObservation, got none$"),
    # a flat vector that is no goal Dict: the extractor alone could not tell
    ("crossq", "cobot7/TrackLine-v0", FLAT, r"^features_extractor_class FlatGoalErrorExtractor: expected a goal Dict "
     r"whose flat vector starts with achieved_goal, desired_goal; cobot7/TrackLine-v0's observation is Box"),
])
def test_a_policy_that_cannot_take_the_observation_is_refused_before_anything_is_built(algo, env_id, hyperparams, match):
    from cobot7_agents import config

    cfg = config.resolve(algo, env_id, hyperparams=hyperparams)
    with pytest.raises(Cobot7ValueError, match=match):
        config.algo_kwargs(cfg, None)
    assert config.algo_kwargs(config.resolve(algo, env_id), None)  # the shipped recipe is fine


def test_the_flat_observation_is_the_sorted_goal_dict_and_adapt_flattens_for_the_model():
    import gymnasium as gym

    import cobot7_env.envs  # noqa: F401

    env = gym.make(REACH, **REACH_KW)
    flat_env = wrappers.wrap(gym.make(REACH, **REACH_KW), wrappers.FLATTEN)
    try:
        assert wrappers.wrap(env, None) is env
        obs, _ = env.reset(seed=4)
        flat, _ = flat_env.reset(seed=4)
        # what FlatGoalErrorExtractor reads: achieved_goal, desired_goal, then the observation
        np.testing.assert_array_equal(flat, np.concatenate([obs["achieved_goal"], obs["desired_goal"], obs["observation"]]))
        seen = []
        predict = wrappers.adapt(lambda o: seen.append(o) or np.zeros(6), wrappers.FLATTEN, env.observation_space)
        predict(obs)
        np.testing.assert_array_equal(seen[0], flat)
        same = wrappers.adapt(seen.append, None, env.observation_space)
        same(obs)
        assert seen[1] is obs
    finally:
        env.close()
        flat_env.close()


@pytest.mark.slow  # the trained runs
def test_a_crossq_reach_run_trains_flat_and_is_scored_on_the_goal_dict(trained, tmp_path):
    from cobot7_agents import bench, cell

    from .common import run_record

    root, dirs = trained
    run = run_record(dirs["crossq"])
    assert run["cfg"]["env_wrapper"] == wrappers.FLATTEN and run["cfg"]["policy"] == "MlpPolicy"
    found = {r["name"]: r for r in bench.find_runs(root)}
    assert dirs["crossq"].name in found  # its model's spaces are the wrapped env's: no mismatch reported
    predict = bench.load_agent(run)
    assert isinstance(predict.model.observation_space, __import__("gymnasium").spaces.Box)
    m = bench.evaluate(REACH, bench.interface_kwargs(run["cfg"]["env_kwargs"]), lambda env: bench.load_agent(run, env),
                       2, 0, max_episode_steps=20)
    assert m["episodes"] == 2 and np.isfinite(m["pos_err_mean_m"])
    # a sweep cell's evaluation of the same model gives the same episodes as cobot7 bench
    cfg = {**run["cfg"], "engines": None}
    rec = cell.evaluate_model(cfg, {"episodes": 2, "seed": 0, "max_episode_steps": 20}, dirs["crossq"] / "model.zip")
    for ep in rec["episodes"]:
        one = bench.evaluate(REACH, bench.interface_kwargs(run["cfg"]["env_kwargs"]),
                             lambda env: bench.load_agent(run, env), 1, ep["seed"], max_episode_steps=20)
        assert ep["pos_err_rms_m"] == one["pos_err_rms_m"]  # deterministic: the same episode


def test_the_cli_says_it_in_one_line_and_makes_no_run_directory(tmp_path, capsys):
    from cobot7_env.cli import main

    out = tmp_path / "crossq_dict"
    rc = main(["train", "--algo", "crossq", "--env", REACH, "--steps", "10", "--out", str(out),
               "--hyperparams", "env_wrapper=null"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("cobot7 train: error: policy MlpPolicy: ")
    assert not out.exists()
