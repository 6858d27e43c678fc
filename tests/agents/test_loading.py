"""cobot7_agents.loading: models saved before the rename (which pickle ``agents.extractors``) keep
loading, with no ``agents`` module importable, and the legacy names are bound only during the load."""
from __future__ import annotations

import base64
import importlib.abc
import json
import sys
import zipfile

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from cobot7_agents import extractors, loading  # noqa: E402

from .common import REACH  # noqa: E402


class _NoAgents(importlib.abc.MetaPathFinder):
    """No ``agents`` package can be imported (the checkout's folder of that name included)."""

    def find_spec(self, name, path=None, target=None):
        if name == "agents" or name.startswith("agents."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


@pytest.fixture
def no_agents(monkeypatch):
    for name in [m for m in sys.modules if m == "agents" or m.startswith("agents.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setattr(sys, "meta_path", [_NoAgents()] + sys.meta_path)


def _old_model(tmp_path, monkeypatch):
    """A SAC model.zip whose policy_kwargs pickle GoalErrorExtractor as agents.extractors's, as the
    files saved before the rename do."""
    import gymnasium as gym
    from stable_baselines3 import SAC

    import cobot7_env.envs  # noqa: F401

    env = gym.make(REACH, control="task", max_episode_steps=5)
    model = SAC("MultiInputPolicy", env, buffer_size=10, learning_starts=0, seed=0, device="cpu",
                policy_kwargs={"net_arch": [8], "features_extractor_class": extractors.GoalErrorExtractor,
                               "features_extractor_kwargs": {"error_scale": 0.02}})
    path = tmp_path / "old.zip"
    with monkeypatch.context() as m:  # pickle by reference under the old module name
        m.setattr(extractors.GoalErrorExtractor, "__module__", "agents.extractors")
        m.setitem(sys.modules, "agents", sys.modules["cobot7_agents"])
        m.setitem(sys.modules, "agents.extractors", extractors)
        model.save(path)
    env.close()
    with zipfile.ZipFile(path) as z:
        data = json.loads(z.read("data"))
    pickled = base64.b64decode(data["policy_kwargs"][":serialized:"])
    assert b"agents.extractors" in pickled and b"cobot7_agents" not in pickled
    return path, model


def test_old_model_loads_through_the_helper_only(tmp_path, monkeypatch, no_agents):
    from stable_baselines3 import SAC

    path, saved = _old_model(tmp_path, monkeypatch)
    assert extractors.GoalErrorExtractor.__module__ == "cobot7_agents.extractors"
    with pytest.raises(ModuleNotFoundError, match="agents"):
        SAC.load(str(path), device="cpu")  # what happened before the helper
    model = loading.load_model(path, "sac", inference=True)
    assert model.policy_kwargs["features_extractor_class"] is extractors.GoalErrorExtractor
    assert isinstance(model.actor.features_extractor, extractors.GoalErrorExtractor)
    obs = {k: v[None] for k, v in saved.observation_space.sample().items()}
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], saved.predict(obs, deterministic=True)[0])
    assert "agents" not in sys.modules and "agents.extractors" not in sys.modules  # bound only during the load
    # --init-actor loads it the same way
    from cobot7_agents.train import _init_actor

    import gymnasium as gym

    env = gym.make(REACH, control="task", max_episode_steps=5)
    fresh = SAC("MultiInputPolicy", env, buffer_size=10, seed=1, device="cpu", policy_kwargs=saved.policy_kwargs)
    _init_actor(fresh, path, env)
    np.testing.assert_array_equal(fresh.predict(obs, deterministic=True)[0], saved.predict(obs, deterministic=True)[0])
    env.close()


def test_legacy_names_leave_existing_modules_alone(monkeypatch):
    import types

    foreign = types.ModuleType("agents")
    monkeypatch.setitem(sys.modules, "agents", foreign)
    monkeypatch.delitem(sys.modules, "agents.extractors", raising=False)
    with loading.legacy_module_names():
        assert sys.modules["agents"] is foreign and sys.modules["agents.extractors"] is extractors
    assert sys.modules["agents"] is foreign and "agents.extractors" not in sys.modules


def test_load_vecnormalize_wraps_an_env(tmp_path):
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import cobot7_env.envs  # noqa: F401

    venv = VecNormalize(DummyVecEnv([lambda: gym.make(REACH, control="task")]), norm_reward=False)
    venv.reset()
    for _ in range(3):
        venv.step(np.zeros((1, 6), np.float32))
    venv.save(tmp_path / "v.pkl")
    env = gym.make(REACH, control="task")
    loaded = loading.load_vecnormalize(tmp_path / "v.pkl", env)
    assert not loaded.training and loaded.venv.envs[0] is env
    obs = env.observation_space.sample()
    for key in obs:
        np.testing.assert_array_equal(loaded.normalize_obs(obs)[key], venv.normalize_obs(obs)[key])
    venv.close()
    env.close()
