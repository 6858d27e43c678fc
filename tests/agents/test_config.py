"""cobot7_agents.config: the shipped files resolve, and every bad key or value is a Cobot7ValueError
naming it before anything is built."""
from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3")

from cobot7_env.errors import Cobot7ValueError  # noqa: E402

from cobot7_agents import ALGOS, config  # noqa: E402

from .common import LINE, REACH  # noqa: E402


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
    kwargs = config.algo_kwargs(cfg, None)  # every shipped key is one the algorithm takes
    assert "n_timesteps" not in kwargs and set(kwargs) <= set(cfg)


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


@pytest.mark.parametrize("pairs, match", [
    (["gamma"], "--hyperparams: expected key=value, got 'gamma'"),
    (["=1"], "expected key=value, got '=1'"),
    (["a..b=1"], "expected key=value, got 'a..b=1'"),
    (["a=1", "a.b=2"], "'a.b=2' sets a key inside 'a'"),
])
def test_parse_pairs_rejects_malformed_pairs(pairs, match):
    with pytest.raises(Cobot7ValueError, match=match):
        config.parse_pairs(pairs, "--hyperparams")


@pytest.mark.parametrize("algo, env_id, hyperparams, match", [
    ("sac", LINE, {"gama": 0.9}, "'gama': not a sac hyperparameter .*expected one of .*gamma"),
    ("ppo", LINE, {"buffer_size": 10}, "'buffer_size': not a ppo hyperparameter"),
    ("sac", LINE, {"verbose": 1}, "'verbose': not a sac hyperparameter"),  # train() sets it
    ("sac", LINE, {"policy_kwargs": {"net_arc": [8]}}, "'net_arc': not a MlpPolicy policy_kwargs entry"),
    ("sac", REACH, {"policy_kwargs": {"features_extractor_kwargs": {"scale": 1}}},
     "'scale': not a features_extractor_kwargs entry"),
    ("sac", LINE, {"policy_kwargs": {"activation_fn": "Relu"}}, "activation_fn: expected a torch.nn class name"),
    ("sac", LINE, {"policy": "BigPolicy"}, "policy: expected one of MlpPolicy"),
    ("td3", LINE, {"noise_type": "pink"}, "noise_type: expected one of normal, ornstein-uhlenbeck, got 'pink'"),
    ("sac", LINE, {"replay_buffer_class": "Mine"}, "replay_buffer_class: expected HerReplayBuffer"),
    ("ppo", LINE, {"learning_rate": "lin_fast"}, "learning_rate: expected a number or lin_<number>, got 'lin_fast'"),
])
def test_algo_kwargs_rejects_bad_keys_and_names(algo, env_id, hyperparams, match):
    with pytest.raises(Cobot7ValueError, match=match):
        config.algo_kwargs(config.resolve(algo, env_id, hyperparams=hyperparams), None)


def test_resolve_rejects_bad_algo_env_file_and_env_kwargs(tmp_path):
    with pytest.raises(Cobot7ValueError, match="--algo: expected one of sac, td3, ppo, tqc, crossq, bc, got 'a2c'"):
        config.resolve("a2c", LINE)
    with pytest.raises(Cobot7ValueError, match="--env: expected a cobot7 env ID .* got 'cobot7/Nope-v0'"):
        config.resolve("sac", "cobot7/Nope-v0")
    with pytest.raises(Cobot7ValueError, match="'foo': not an env kwarg of cobot7/TrackLine-v0"):
        config.resolve("sac", LINE, env_kwargs={"foo": 1})
    assert config.resolve("sac", LINE, env_kwargs={"max_episode_steps": 5})["env_kwargs"]["max_episode_steps"] == 5
    missing = tmp_path / "none.yaml"
    with pytest.raises(FileNotFoundError) as err:
        config.resolve("sac", LINE, path=missing)
    assert err.value.filename == str(missing) and str(err.value).startswith(f"--config {missing}: ")
    other = tmp_path / "other.yaml"
    other.write_text("cobot7/Reach-v0: {n_timesteps: 10}\n")
    with pytest.raises(Cobot7ValueError, match=r"expected an entry for 'cobot7/TrackLine-v0' .*\['cobot7/Reach-v0'\]"):
        config.resolve("sac", LINE, path=other)
    other.write_text("[1, 2\n")
    with pytest.raises(Cobot7ValueError, match="expected YAML"):
        config.resolve("sac", LINE, path=other)
    other.write_text("- 1\n")
    with pytest.raises(Cobot7ValueError, match="expected a mapping of env ID"):
        config.resolve("sac", LINE, path=other)
    other.write_text("default: {policy: MlpPolicy}\n")
    cfg = config.resolve("sac", LINE, path=other)
    with pytest.raises(Cobot7ValueError, match="has no n_timesteps; pass --steps"):
        config.require(cfg, ("n_timesteps",), "; pass --steps")


@pytest.mark.parametrize("algo, env_id", config.ZOO_RECIPES)
def test_shipped_zoo_files_are_what_the_generator_writes(algo, env_id):
    """agents/zoo/*.yml is generated from agents/configs/ (the numbers live there once):
    after editing a config, regenerate with ``python -m cobot7_agents.config``."""
    path = config.zoo_path(algo, env_id)
    assert path.is_file(), f"{path} missing: run python -m cobot7_agents.config"
    assert path.read_text() == config.zoo_yaml(algo, env_id), \
        f"{path} differs from agents/configs/{algo}_reach.yaml: run python -m cobot7_agents.config"


def test_zoo_entry_keeps_the_project_keys_out_and_names_classes_by_import_path():
    cfg = config.resolve("sac", REACH)
    entry = config.zoo_entry("sac", REACH)
    assert not set(entry) & set(config.PROJECT_KEYS + config.NON_ALGO_KEYS)
    assert "checkpoint_freq" in cfg and "checkpoint_freq" not in entry
    assert set(config.META_KEYS) == set(config.ZOO_KEYS + config.PROJECT_KEYS)
    for key in ("n_timesteps", "env_kwargs", "replay_buffer_kwargs", "learning_rate", "gamma"):
        assert entry[key] == cfg[key]
    assert entry["replay_buffer_class"] == "HerReplayBuffer"  # the zoo evaluates it (and enjoy greps it)
    assert "__import__('cobot7_agents.extractors', fromlist=['GoalErrorExtractor']).GoalErrorExtractor" \
        in entry["policy_kwargs"]
    import torch.nn as nn

    from cobot7_agents.extractors import GoalErrorExtractor

    kwargs = eval(entry["policy_kwargs"], {"nn": nn})  # as the zoo does
    assert kwargs == {**cfg["policy_kwargs"], "features_extractor_class": GoalErrorExtractor}
    assert config.zoo_expression({"activation_fn": nn.Tanh, "net_arch": {"pi": [8], "vf": (8,)}}) == \
        "dict(activation_fn=nn.Tanh, net_arch=dict(pi=[8], vf=(8,)))"
    td3 = config.zoo_entry("td3", REACH, path=None)
    assert (td3["noise_type"], td3["noise_std"]) == ("normal", 0.1)
    with pytest.raises(Cobot7ValueError, match="--algo: expected one of sac, td3, ppo, tqc, crossq, got 'bc'"):
        config.zoo_entry("bc", REACH)


def test_an_env_no_config_knows_gets_the_generic_default():
    from ..envs.test_custom_task import HOLD_MODULE_ID  # registers a new task's ID (a Box observation)

    assert config.config_path("sac", HOLD_MODULE_ID) is None
    cfg = config.resolve("sac", HOLD_MODULE_ID)
    assert cfg == {"algo": "sac", "env_id": HOLD_MODULE_ID, "config_file": None, "env_kwargs": {"control": "torque"},
                   "policy": "MlpPolicy", "n_envs": 1, "normalize": False, "checkpoint_freq": 10000}
    assert config.algo_kwargs(cfg, None) == {}  # SB3's own hyperparameters
    assert config.resolve("ppo", HOLD_MODULE_ID, control="task")["env_kwargs"] == {"control": "task"}
    with pytest.raises(Cobot7ValueError, match="no shipped config for sac"):
        config.zoo_path("sac", HOLD_MODULE_ID)


def test_the_config_file_is_the_one_with_an_entry_and_the_policy_reads_the_space():
    assert [config.config_path("sac", e).name for e in (REACH, LINE)] == ["sac_reach.yaml", "sac_track.yaml"]
    assert config.config_path("bc", "cobot7/TrackRandom-v0").name == "bc_track.yaml"
    assert config.config_path("sac", "cobot7_env.envs:" + REACH).name == "sac_reach.yaml"  # module:ID
    assert config.resolve("bc", REACH)["policy"] == "MultiInputPolicy"  # bc_reach.yaml names none
    assert config.resolve("bc", LINE)["policy"] == "MlpPolicy"


def test_the_randomisation_holds_both_scored_plants_and_each_reset_draws_in_its_ranges():
    import gymnasium as gym
    import numpy as np

    for key, value in {**config.MISMATCH, "payload_mass": 0.0, "joint_friction": 0.0}.items():
        lo, hi = config.RANDOMIZE[key]
        assert lo <= value <= hi, key  # the nominal plant and the mismatch are both inside
    lo, hi = config.RANDOMIZE["torque_delay_ticks"]
    assert (lo, hi) == (0, 2)  # issue 25: a delay of 0-2 ticks
    env = gym.make(LINE, plant="ideal", randomize=config.RANDOMIZE)
    robot, draws = env.unwrapped.robot, []
    env.reset(seed=0)
    for _ in range(20):
        draws.append(robot.plant_values)
        env.reset()
    env.close()
    for key, (lo, hi) in config.RANDOMIZE.items():
        values = np.array([d[key] for d in draws], float)
        assert (lo <= values).all() and (values <= hi).all() and values.std() > 0, key


def test_tqc_is_sb3_contribs_and_a_missing_contrib_names_the_extra(monkeypatch):
    import sys

    from sb3_contrib import TQC

    assert config.algo_class("tqc") is TQC
    monkeypatch.setitem(sys.modules, "sb3_contrib", None)  # as if not installed
    with pytest.raises(ImportError, match=r"needs the rl extra \(sb3_contrib is not installed\): pip install"):
        config.algo_class("tqc")
