"""The environments' docstrings (envs/_doc.py): sections, spaces, arguments and numbers from the code."""
from __future__ import annotations

import inspect
import re

import gymnasium as gym
import pytest

from cobot7_env.envs import ENV_IDS
from cobot7_env.model import Model
from cobot7_env.motion.clik import ClikConfig

from ._util import make

HEADINGS = ("Description", "Action Space", "Observation Space", "Rewards", "Starting State",
            "Episode End", "Arguments", "Version History")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_docstring_matches_code(env_id):
    env = make(env_id).unwrapped
    doc = inspect.getdoc(type(env))
    positions = [doc.index(f"## {h}") for h in HEADINGS]
    assert positions == sorted(positions)
    assert str(env.observation_space) in doc
    obs_section = doc[doc.index("## Observation Space"):doc.index("## Rewards")]
    last = max(int(m.group(2) or m.group(1)) for m in re.finditer(r"^\| (\d+)(?:-(\d+))? \|", obs_section, re.M))
    space = env.observation_space["observation"] if isinstance(env.observation_space, gym.spaces.Dict) \
        else env.observation_space
    assert last + 1 == space.shape[0]
    args_section = doc[doc.index("## Arguments"):doc.index("## Version History")]
    rows = dict(re.findall(r"^\| `(\w+)` \| `(.*?)` \|", args_section, re.M))
    params = {n: p.default for n, p in inspect.signature(type(env).__init__).parameters.items() if n != "self"}
    assert list(rows) == list(params)
    for name, default in params.items():
        assert rows[name] == repr(default), name
    assert env_id in doc
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_docstring_numbers_are_the_code_numbers(env_id):
    doc = inspect.getdoc(type(make(env_id).unwrapped))
    model, clik = Model.default(), ClikConfig()
    tau = ", ".join(f"{x:g}" for x in model.tau_max)
    assert f"tau_max = ({tau}) N m" in doc
    assert f"K = {clik.K:g}, alpha = {clik.alpha:g}" in doc
    assert f"qd_max = {model.qd_max[0]:g} rad/s" in doc and len(set(model.qd_max)) == 1


def test_docstring_case_numbers_are_the_model_files():
    """The paper's cases in the Track table and Reach's start come from data/cobot7.toml (read
    here with tomllib), the episode lengths from the registration."""
    from pathlib import Path

    import numpy as np
    import tomllib

    import cobot7_env

    cases = tomllib.loads((Path(cobot7_env.__file__).parent / "data" / "cobot7.toml").read_text())["cases"]

    def point(p) -> str:
        return "(" + ", ".join(f"{x:g}" for x in p) + ")"

    track = inspect.getdoc(type(make("cobot7/TrackLine-v0").unwrapped))
    line, circle = cases["line"], cases["circle"]
    radius = np.linalg.norm(np.subtract(circle["B"], circle["A"])) / 2
    rows = {
        "cobot7/TrackLine-v0": f"A = {point(line['A'])} to B = {point(line['B'])} m | {line['duration_s']:g} s, "
                               f"{gym.spec('cobot7/TrackLine-v0').max_episode_steps} steps |",
        "cobot7/TrackCircle-v0": f"half circle A to B, R = {radius:.5f} m | {circle['duration_s']:g} s, "
                                 f"{gym.spec('cobot7/TrackCircle-v0').max_episode_steps} steps |",
    }
    for env_id, row in rows.items():
        assert row in next(r for r in track.splitlines() if r.startswith(f"| `{env_id}`")), env_id
    reach = inspect.getdoc(type(make("cobot7/Reach-v0").unwrapped))
    assert f"(tool down at {point(line['A'])} m)" in reach
    assert f"``max_episode_steps`` = {gym.spec('cobot7/Reach-v0').max_episode_steps} " in reach
