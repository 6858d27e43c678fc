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

from cobot7_env.errors import Cobot7ValueError

#: The extractors a config may name in ``policy_kwargs.features_extractor_class``.
__all__ = ["GoalErrorExtractor"]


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
            raise Cobot7ValueError(
                f"features_extractor_class GoalErrorExtractor: expected a goal-conditioned "
                f"Dict observation with {self.KEYS}; missing {missing}"
            )
        if not error_scale > 0:
            raise Cobot7ValueError(
                f"features_extractor_kwargs.error_scale: expected a goal error > 0 (m), got {error_scale!r}"
            )
        sizes = {k: int(observation_space.spaces[k].shape[0]) for k in self.KEYS}  # type: ignore[index]  # Boxes: shapes set
        if sizes["achieved_goal"] != sizes["desired_goal"]:
            raise Cobot7ValueError(
                f"GoalErrorExtractor: expected achieved_goal and desired_goal of one size, got {sizes}"
            )
        super().__init__(observation_space, sum(sizes.values()) + sizes["desired_goal"])
        self.error_scale = float(error_scale)

    def forward(self, observations: dict) -> th.Tensor:
        a, d = observations["achieved_goal"], observations["desired_goal"]
        return th.cat([a, d, observations["observation"], (d - a) / self.error_scale], dim=1)
