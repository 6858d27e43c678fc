"""Camera observations (obs_mode, cameras, image_size) on every env ID and plant: SB3's image
convention, both checkers, seeded frames to the byte, the state part unchanged, bad input."""
from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
from gymnasium import spaces

from cobot7_env.envs import ENV_IDS
from cobot7_env.envs.core import N_PATH_MARKERS
from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError
from cobot7_env.plants import base
from cobot7_env.plants.base import MAX_IMAGE_SIZE, PlantInfo

from ._util import flat, make

PIXEL_MODES = ("rgb", "rgbd", "state+rgb")
PLANTS = ("pybullet", "ideal", "mujoco", "fmu")


def _steps(env, seed: int, n: int) -> list:
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        obs, _, terminated, truncated, _ = env.step(0.1 * env.action_space.sample())
        out.append(obs)
        if terminated or truncated:
            out.append(env.reset()[0])
    return out


@pytest.mark.parametrize("mode", PIXEL_MODES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_image_observations_follow_sb3s_convention(env_id, mode):
    from stable_baselines3.common.preprocessing import is_image_space

    env = make(env_id, obs_mode=mode, cameras=("scene", "wrist"), image_size=(48, 64))
    space = env.observation_space
    assert isinstance(space, spaces.Dict)
    for camera in ("scene", "wrist"):
        box = space[camera]
        assert box.dtype == np.uint8 and box.shape == (48, 64, 4 if mode == "rgbd" else 3)
        assert is_image_space(box, check_channels=True)
    for obs in _steps(env, 0, 3):
        assert space.contains(obs)
        assert obs["scene"].std() > 5  # a picture, not a blank
    state_keys = set(space) - {"scene", "wrist"}
    goal = env_id == "cobot7/Reach-v0"
    if mode == "state+rgb":
        assert state_keys == ({"observation", "achieved_goal", "desired_goal"} if goal else {"state"})
    else:
        assert state_keys == ({"achieved_goal", "desired_goal"} if goal else set())
    env.close()


@pytest.mark.parametrize("mode", PIXEL_MODES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_of_both_checkers_passes(env_id, mode):
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make(env_id, obs_mode=mode, image_size=40).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        warnings.filterwarnings("ignore", message=".*infinity")  # the state's unbounded Box
        gym_check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=False)
    env.close()


@pytest.mark.parametrize("plant", PLANTS)
def test_seeded_frames_are_reproducible_to_the_byte(plant):
    if plant == "mujoco":
        pytest.importorskip("mujoco")
    runs = []
    for _ in range(2):
        env = make("cobot7/Reach-v0", obs_mode="rgbd", cameras=("scene", "wrist"), image_size=56, plant=plant)
        runs.append(_steps(env, 11, 5))
        env.close()
    for a, b in zip(*runs):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(runs[0][0]["scene"], runs[0][-1]["scene"])  # the arm moved


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_state_part_is_the_state_observation(env_id):
    state = _steps(make(env_id), 3, 4)
    both = _steps(make(env_id, obs_mode="state+rgb", image_size=32), 3, 4)
    for s, b in zip(state, both):
        if isinstance(s, dict):
            for key in s:
                np.testing.assert_array_equal(b[key], s[key])
        else:
            np.testing.assert_array_equal(b["state"], s)


def test_default_observation_is_v0s():
    env, explicit = make("cobot7/TrackLine-v0"), make("cobot7/TrackLine-v0", obs_mode="state")
    assert env.observation_space == explicit.observation_space and isinstance(env.observation_space, spaces.Box)
    for a, b in zip(_steps(env, 5, 3), _steps(explicit, 5, 3)):
        np.testing.assert_array_equal(flat(a), flat(b))


@pytest.mark.parametrize("plant", ["ideal", "fmu"])
def test_a_plant_without_a_renderer_gives_the_pybullet_plants_images_at_the_same_state(plant):
    # at reset both arms are at the same pose: the render-only scene draws what PyBullet's plant does
    obs = [make("cobot7/TrackCircle-v0", obs_mode="rgbd", cameras=("scene", "wrist"), image_size=48, plant=p)
           .reset(seed=2)[0] for p in (plant, "pybullet")]
    for camera in ("scene", "wrist"):
        np.testing.assert_array_equal(obs[0][camera], obs[1][camera])


def test_a_copy_observes_as_the_original():
    env = make("cobot7/Reach-v0", obs_mode="rgb", image_size=48)
    env.reset(seed=6)
    env.step(np.zeros(7))
    twin = pickle.loads(pickle.dumps(env))
    action = np.full(7, 0.05, np.float32)
    a, b = env.step(action)[0], twin.step(action)[0]
    np.testing.assert_array_equal(a["scene"], b["scene"])
    env.close()
    twin.close()


class _NoDepthRenderer:
    renders_depth = False


class _FlatPlant:
    """A plant whose own renderer has no depth (for the rgbd refusal)."""

    renders_depth = False

    def __init__(self, model, dt=1e-3, **opts):
        from cobot7_env.plants.ideal import IdealPlant

        self._plant = IdealPlant(model, dt)

    @property
    def renderer(self):
        return _NoDepthRenderer()

    def __getattr__(self, name):
        return getattr(self._plant, name)


def test_bad_input_is_refused_before_any_state_changes(monkeypatch):
    with pytest.raises(Cobot7ValueError, match=r"cameras: unknown camera 'top'; expected names of \['scene', 'wrist'\]"):
        make("cobot7/Reach-v0", obs_mode="rgb", cameras=("top",))
    with pytest.raises(Cobot7ValueError, match=rf"image_size: expected a number of pixels in \[1, {MAX_IMAGE_SIZE}\]"):
        make("cobot7/TrackLine-v0", obs_mode="rgb", image_size=MAX_IMAGE_SIZE + 1)
    with pytest.raises(Cobot7TypeError, match=r"image_size: expected an int number of pixels or a \(height, width\)"):
        make("cobot7/TrackLine-v0", obs_mode="rgb", image_size="84")
    with pytest.raises(Cobot7ValueError, match=r"obs_mode: expected one of \['state', 'rgb', 'rgbd', 'state\+rgb'\], got 'pixels'"):
        make("cobot7/TrackLine-v0", obs_mode="pixels")
    with pytest.raises(Cobot7ValueError, match="render_mode='human' needs a plant with a GUI"):
        make("cobot7/TrackLine-v0", render_mode="human", plant="ideal")
    monkeypatch.setitem(base._REGISTRY, "flat", PlantInfo("flat", _FlatPlant))
    env = make("cobot7/TrackLine-v0", obs_mode="rgb", plant="flat")  # rgb is fine: no depth asked
    env.close()
    with pytest.raises(Cobot7ValueError, match=r"obs_mode='rgbd' needs a renderer with depth, but plant 'flat'"):
        make("cobot7/TrackLine-v0", obs_mode="rgbd", plant="flat")


def test_an_ended_episodes_images_are_black_and_in_the_space():
    env = make("cobot7/TrackLine-v0", obs_mode="rgb", image_size=32).unwrapped
    env.reset(seed=0)
    env.robot.q = np.full(7, np.nan)  # as a diverged plant leaves it
    images = env._drawing.images(env.cameras, env.image_size, False)
    assert images["scene"].shape == (32, 32, 3) and not images["scene"].any()
    env.close()


def test_reachs_hidden_reference_is_not_drawn_only_its_goal():
    # the state observation hides the expert's straight-line reference: so do the pictures
    env = make("cobot7/Reach-v0", obs_mode="rgb", image_size=32).unwrapped
    env.reset(seed=0)
    assert len(env._markers) == 1  # the goal
    track = make("cobot7/TrackLine-v0", obs_mode="rgb", image_size=32).unwrapped
    track.reset(seed=0)
    assert len(track._markers) == N_PATH_MARKERS  # the path, which the state observation gives
    state = make("cobot7/Reach-v0", render_mode="rgb_array").unwrapped
    state.reset(seed=0)
    assert len(state._markers) == N_PATH_MARKERS + 1  # a state env's frames still show the reference
    for e in (env, track, state):
        e.close()
