"""Features extractors for goal-conditioned policies (SB3 ``policy_kwargs.features_extractor_class``).

A Reach policy must stop within a centimetre of the goal, but ``MultiInputPolicy`` sees the goal and
the end-effector position as two vectors of ~0.3 m each: the millimetres that decide success are a
small difference of large inputs. :class:`GoalErrorExtractor` hands the network that difference
directly, scaled, beside the flattened observation. It is computed inside the policy from the two
goal entries, so HER's relabelling of ``desired_goal`` stays consistent (the ``observation`` entry
never depends on the goal).
"""
from __future__ import annotations

import gymnasium as gym
import torch as th
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


class GoalErrorExtractor(BaseFeaturesExtractor):
    """Flatten ``observation``, ``achieved_goal``, ``desired_goal`` and append
    ``(desired_goal - achieved_goal) / error_scale``.

    Args:
        observation_space: a Dict space with the three goal-conditioned entries.
        error_scale: the goal error (m) that becomes 1 in the feature.
    """

    KEYS = ("achieved_goal", "desired_goal", "observation")

    def __init__(self, observation_space: gym.spaces.Dict, error_scale: float = 0.02):
        missing = [k for k in self.KEYS if k not in observation_space.spaces]
        if missing:
            raise ValueError(f"GoalErrorExtractor needs a goal-conditioned Dict observation; missing {missing}")
        if not error_scale > 0:
            raise ValueError(f"error_scale must be > 0, got {error_scale!r}")
        sizes = {k: int(observation_space.spaces[k].shape[0]) for k in self.KEYS}
        if sizes["achieved_goal"] != sizes["desired_goal"]:
            raise ValueError(f"achieved_goal and desired_goal differ in size: {sizes}")
        super().__init__(observation_space, sum(sizes.values()) + sizes["desired_goal"])
        self.error_scale = float(error_scale)

    def forward(self, observations: dict) -> th.Tensor:
        a, d = observations["achieved_goal"], observations["desired_goal"]
        return th.cat([a, d, observations["observation"], (d - a) / self.error_scale], dim=1)
