"""Layer 6, the cobot7 Gymnasium environments; importing this module registers their IDs.

| ID | entry point | max_episode_steps |
|---|---|---|
| `cobot7/TrackCircle-v0` | `cobot7_env.envs.track:TrackEnv` (path="circle") | 500 (5 s) |
| `cobot7/TrackLine-v0` | `cobot7_env.envs.track:TrackEnv` (path="line") | 300 (3 s) |
| `cobot7/TrackRandom-v0` | `cobot7_env.envs.track:TrackEnv` (path="random") | 400 (4 s) |
| `cobot7/Reach-v0` | `cobot7_env.envs.reach:ReachEnv` | 200 (2 s) |

Step counts are at the default 100 Hz action rate. Entry points are lazy strings: registering
imports neither PyBullet nor the environments. Each ID's ``vector_entry_point`` is
:mod:`cobot7_env.envs.vector`'s native vector env (``gym.make_vec(ID, N,
vectorization_mode="vector_entry_point")``).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__all__ = ["ENV_IDS"]

ENV_IDS = ("cobot7/TrackCircle-v0", "cobot7/TrackLine-v0", "cobot7/TrackRandom-v0", "cobot7/Reach-v0")

_SPECS = {
    "cobot7/TrackCircle-v0": ("cobot7_env.envs.track:TrackEnv", 500, {"path": "circle"}),
    "cobot7/TrackLine-v0": ("cobot7_env.envs.track:TrackEnv", 300, {"path": "line"}),
    "cobot7/TrackRandom-v0": ("cobot7_env.envs.track:TrackEnv", 400, {"path": "random"}),
    "cobot7/Reach-v0": ("cobot7_env.envs.reach:ReachEnv", 200, {}),
}

for _id, (_entry, _steps, _kwargs) in _SPECS.items():
    if _id not in registry:  # re-import (e.g. importlib.reload) must not warn about re-registering
        _vector = "cobot7_env.envs.vector:make_" + _id.split("/")[1].split("-")[0].lower()
        register(id=_id, entry_point=_entry, max_episode_steps=_steps, kwargs=_kwargs, vector_entry_point=_vector)
