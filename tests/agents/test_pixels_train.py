"""Pixel training smoke test: SB3's SAC with its CNN (MultiInputPolicy's CombinedExtractor, NatureCNN
per camera) on Reach with camera observations, unchanged SB3 code (issue 28 item 2)."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")


@pytest.mark.slow
def test_sac_trains_on_reach_from_pixels(tmp_path):
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import SAC
    from stable_baselines3.common.torch_layers import NatureCNN

    import cobot7_env.envs  # noqa: F401  (registers the IDs)

    env = gym.make("cobot7/Reach-v0", control="task", obs_mode="rgb", image_size=40)
    model = SAC(
        "MultiInputPolicy",
        env,
        buffer_size=1_000,
        learning_starts=100,
        batch_size=32,
        train_freq=1,
        policy_kwargs={"net_arch": [64, 64]},
        seed=0,
        device="cpu",
    )
    extractor = model.policy.actor.features_extractor
    assert isinstance(extractor.extractors["scene"], NatureCNN)  # the image key went to a CNN
    before = [p.detach().clone() for p in extractor.extractors["scene"].parameters()]
    model.learn(total_timesteps=200)
    stored = model.replay_buffer.observations["scene"]
    assert stored.dtype == np.uint8 and stored.shape[-3:] == (3, 40, 40)  # SB3 stored it channel-first
    assert model.replay_buffer.size() == 200
    after = list(extractor.extractors["scene"].parameters())
    assert any(not th.equal(a, b) for a, b in zip(after, before))  # the CNN itself learned
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    model.save(tmp_path / "sac_pixels")
    again = SAC.load(tmp_path / "sac_pixels", device="cpu")
    np.testing.assert_array_equal(again.predict(obs, deterministic=True)[0], action)
    env.close()
