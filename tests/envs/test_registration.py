"""The registered IDs (envs/__init__.py): entry points, the time limits, a fresh interpreter."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from cobot7_env.envs.reach import ReachEnv
from cobot7_env.envs.track import TrackEnv

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("cls, registered", [(TrackEnv, "cobot7/TrackLine-v0"), (ReachEnv, "cobot7/Reach-v0")])
def test_registered_entry_points(cls, registered):
    spec = gym.spec(registered)
    module, name = spec.entry_point.split(":")
    assert (cls.__module__, cls.__name__) == (module, name)


@pytest.mark.parametrize("env_id, steps", [("cobot7/TrackLine-v0", 300), ("cobot7/TrackCircle-v0", 500),
                                           ("cobot7/TrackRandom-v0", 400), ("cobot7/Reach-v0", 200)])
def test_truncation_by_registered_time_limit(env_id, steps):
    assert gym.spec(env_id).max_episode_steps == steps
    # Run an episode to its end: residual mode with a zero action (the env's own computed torque
    # tracks the reference), so no joint limit ends it early; truncated comes at exactly ``steps``.
    env = gym.make(env_id, control="residual")
    env.reset(seed=0)
    zero = np.zeros(7, np.float32)
    for n in range(1, steps + 1):
        _, _, terminated, truncated, info = env.step(zero)
        assert not terminated
        assert truncated == (n == steps), n
    assert info["time_s"] == pytest.approx(steps * 0.01)
    env.close()


def test_gym_make_with_package_prefix_in_fresh_interpreter():
    code = ("import gymnasium as gym; env = gym.make('cobot7_env:cobot7/TrackLine-v0'); "
            "env.reset(seed=0); env.close(); print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert out.returncode == 0 and "ok" in out.stdout, out.stderr[-2000:]
