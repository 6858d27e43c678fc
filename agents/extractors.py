"""Features extractors for goal-conditioned policies (SB3 ``policy_kwargs.features_extractor_class``).

A Reach policy must stop within a centimetre of the goal, but ``MultiInputPolicy`` sees the goal and
the end-effector position as two vectors of ~0.3 m each: the millimetres that decide success are a
small difference of large inputs. :class:`GoalErrorExtractor` hands the network that difference
directly, scaled, beside the flattened observation. It is computed inside the policy from the two
goal entries, so HER's relabelling of ``desired_goal`` stays consistent (the ``observation`` entry
never depends on the goal).

:class:`PixelGoalExtractor` is the same for camera observations (``obs_mode="rgb"``): each image
key through SB3's NatureCNN, as ``MultiInputPolicy``'s CombinedExtractor does, beside the goal
error; with ``see_achieved_goal=False`` the network gets neither the hand's position nor the error,
only the pictures and the goal, so it must read where the hand is from the pictures (and it refuses
an observation whose other vectors, e.g. ``state+rgb``'s joint state and hand position, would
show it). With HER, the pictures show the episode's goal and not the relabelled one.
"""

from __future__ import annotations

import gymnasium as gym
import torch as th
from stable_baselines3.common.preprocessing import get_flattened_obs_dim, is_image_space, is_image_space_channels_first
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, NatureCNN

from cobot7_env.errors import Cobot7ValueError

#: The extractors a config may name in ``policy_kwargs.features_extractor_class``.
__all__ = ["GoalErrorExtractor", "FlatGoalErrorExtractor", "PixelGoalExtractor"]


def _check_error_scale(error_scale) -> None:
    if not error_scale > 0:
        raise Cobot7ValueError(
            f"features_extractor_kwargs.error_scale: expected a goal error > 0 (m), got {error_scale!r}"
        )


class GoalErrorExtractor(BaseFeaturesExtractor):
    """Flatten ``observation``, ``achieved_goal``, ``desired_goal`` and append
    ``(desired_goal - achieved_goal) / error_scale``.

    Args:
        observation_space: a Dict space with the three goal-conditioned entries.
        error_scale: the goal error (m) that becomes 1 in the feature.
    """

    KEYS = ("achieved_goal", "desired_goal", "observation")

    def __init__(self, observation_space: gym.spaces.Dict, error_scale: float = 0.02):
        if not isinstance(observation_space, gym.spaces.Dict):  # e.g. the goal Dict flattened
            raise Cobot7ValueError(
                f"features_extractor_class GoalErrorExtractor: expected a goal-conditioned Dict observation "
                f"with {self.KEYS}, got {observation_space} (a flattened one: FlatGoalErrorExtractor)"
            )
        missing = [k for k in self.KEYS if k not in observation_space.spaces]
        if missing:
            raise Cobot7ValueError(
                f"features_extractor_class GoalErrorExtractor: expected a goal-conditioned "
                f"Dict observation with {self.KEYS}; missing {missing}"
            )
        _check_error_scale(error_scale)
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


class FlatGoalErrorExtractor(BaseFeaturesExtractor):
    """:class:`GoalErrorExtractor`'s features, the same numbers, from the goal Dict flattened by
    ``gymnasium.wrappers.FlattenObservation`` (a config's ``env_wrapper``), for an algorithm that
    takes no Dict observation (sb3-contrib's CrossQ): gymnasium's Dict sorts its keys, so the flat
    vector is ``achieved_goal``, ``desired_goal``, ``observation``, and the goal error is appended.

    Args:
        observation_space: the flattened goal Dict, a 1-D Box.
        goal_size: the entries of each goal (Reach's: 3, a position).
        error_scale: the goal error (m) that becomes 1 in the feature.
    """

    def __init__(self, observation_space: gym.spaces.Box, goal_size: int = 3, error_scale: float = 0.02):
        shape = getattr(observation_space, "shape", None)
        if not isinstance(observation_space, gym.spaces.Box) or shape is None or len(shape) != 1:
            raise Cobot7ValueError(
                f"features_extractor_class FlatGoalErrorExtractor: expected a flat Box observation "
                f"(env_wrapper gymnasium.wrappers.FlattenObservation of a goal Dict), got {observation_space}"
            )
        if isinstance(goal_size, bool) or not isinstance(goal_size, int) or not 1 <= goal_size <= shape[0] // 2:
            raise Cobot7ValueError(
                f"features_extractor_kwargs.goal_size: expected an int in 1..{shape[0] // 2} (the entries "
                f"of achieved_goal, the first of the flat observation of size {shape[0]}), got {goal_size!r}"
            )
        _check_error_scale(error_scale)
        super().__init__(observation_space, shape[0] + goal_size)
        self.goal_size, self.error_scale = goal_size, float(error_scale)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        g = self.goal_size
        a, d = observations[:, :g], observations[:, g : 2 * g]
        return th.cat([observations, (d - a) / self.error_scale], dim=1)


class PixelGoalExtractor(BaseFeaturesExtractor):
    """NatureCNN features of every image key, the other vector keys flattened, and, with
    ``see_achieved_goal``, ``achieved_goal`` and ``(desired_goal - achieved_goal) / error_scale``.

    Args:
        observation_space: a goal-conditioned Dict space with at least one image key.
        error_scale: the goal error (m) that becomes 1 in the feature.
        cnn_output_dim: features per image (CombinedExtractor's default, 256).
        see_achieved_goal: False hides the hand's position (and so the error) from the network.
    """

    GOALS = ("achieved_goal", "desired_goal")

    def __init__(
        self,
        observation_space: gym.spaces.Dict,
        error_scale: float = 0.02,
        cnn_output_dim: int = 256,
        see_achieved_goal: bool = True,
    ):
        spaces = observation_space.spaces
        missing = [k for k in self.GOALS if k not in spaces]
        images = [k for k, space in spaces.items() if k not in self.GOALS and is_image_space(space)]
        if missing or not images:
            raise Cobot7ValueError(
                f"features_extractor_class PixelGoalExtractor: expected a goal-conditioned Dict observation "
                f"with {self.GOALS} and an image key (obs_mode 'rgb', 'rgbd' or 'state+rgb'); got keys {sorted(spaces)}"
            )
        _check_error_scale(error_scale)
        if isinstance(cnn_output_dim, bool) or not isinstance(cnn_output_dim, int) or cnn_output_dim < 1:
            raise Cobot7ValueError(
                f"features_extractor_kwargs.cnn_output_dim: expected an int >= 1, got {cnn_output_dim!r}"
            )
        if not isinstance(see_achieved_goal, bool):
            raise Cobot7ValueError(
                f"features_extractor_kwargs.see_achieved_goal: expected true or false, got {see_achieved_goal!r}"
            )
        vectors = [k for k in spaces if k not in self.GOALS and k not in images]
        if not see_achieved_goal and vectors:  # e.g. state+rgb's observation holds the hand's position
            raise Cobot7ValueError(
                f"features_extractor_kwargs.see_achieved_goal: false hides the hand's position, but the "
                f"observation's {vectors} would show it; expected obs_mode 'rgb' or 'rgbd' (pictures and goals only)"
            )
        last = [k for k in images if not is_image_space_channels_first(spaces[k])]  # type: ignore[arg-type]  # Boxes
        if last:
            raise Cobot7ValueError(
                f"PixelGoalExtractor: expected channel-first pictures (SB3's VecTransposeImage, which its "
                f"algorithms apply themselves), got {last} of shape {spaces[last[0]].shape}"
            )
        goal = int(spaces["desired_goal"].shape[0])  # type: ignore[index]  # a Box: its shape is set
        keys = [k for k in spaces if k != "achieved_goal" or see_achieved_goal]
        extractors = {
            k: NatureCNN(spaces[k], features_dim=cnn_output_dim) if k in images else th.nn.Flatten() for k in keys
        }
        size = sum(cnn_output_dim if k in images else get_flattened_obs_dim(spaces[k]) for k in keys)
        super().__init__(observation_space, size + (goal if see_achieved_goal else 0))
        self.extractors = th.nn.ModuleDict(extractors)
        self.error_scale, self.see_achieved_goal = float(error_scale), see_achieved_goal

    def forward(self, observations: dict) -> th.Tensor:
        parts = [extractor(observations[k]) for k, extractor in self.extractors.items()]
        if self.see_achieved_goal:
            parts.append((observations["desired_goal"] - observations["achieved_goal"]) / self.error_scale)
        return th.cat(parts, dim=1)
