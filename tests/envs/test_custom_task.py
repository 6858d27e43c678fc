"""A new task on the existing arm, from scratch (the three pieces of cobot7_env/tasks/interface.py):
a task that is neither Track nor Reach, its env on the shared arguments, one registration. It passes
Gymnasium's checker and trains with ``cobot7 train`` (the agents' generic default) in every control
mode on two plants."""
from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.envs.registration import register, registry

from cobot7_env.envs import arguments
from cobot7_env.envs.arguments import Argument
from cobot7_env.envs.core import Cobot7Env
from cobot7_env.envs.modes import CONTROL_MODES
from cobot7_env.model import kinematics as kin
from cobot7_env.motion.cases import start_configuration
from cobot7_env.tasks.base import Reference
from cobot7_env.tasks.interface import Task

ROOT = Path(__file__).resolve().parents[2]
HOLD_ID = "cobot7test/Hold-v0"
#: The ID as ``cobot7 train --env`` takes it in a process that has not imported this module.
HOLD_MODULE_ID = f"{__name__}:{HOLD_ID}"
PLANTS = ("pybullet", "ideal")
HOLD_S = 1.0


def _still(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    zero = np.zeros_like(q)
    return q, zero, zero


def hold_reference(model, q0: np.ndarray, dt: float, t_f: float) -> Reference:
    """The reference of standing still at q0 for t_f seconds (every tick the same pose)."""
    n = round(t_f / dt)
    T = kin.fk(model, q0)
    eta = np.tile(kin.pose_vector(T), (n + 1, 1))
    R = np.tile(T[:3, :3], (n + 1, 1, 1))
    return Reference(dt, t_f, eta, np.zeros_like(eta), R, functools.partial(_still, np.tile(q0, (n + 1, 1))))


class HoldTask(Task):
    """Hold the paper's line-case start pose; success while every joint is within ``tolerance``
    (a fraction of its half range) of it. A Box observation with a success test, and no goal."""

    has_success, reward_terms = True, ("hold", "effort")

    def __init__(self, model, dt: float, tolerance: float, joint_limits: str):
        self.model, self.dt, self.tolerance, self.joint_limits = model, dt, tolerance, joint_limits
        self.observation_space = spaces.Box(-np.inf, np.inf, (21,), np.float32)
        self.q0 = start_configuration(model, "line")
        self.q0_norm = 2.0 * (self.q0 - model.q_mid) / (model.q_max - model.q_min)

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        self.reference = hold_reference(self.model, self.q0, self.dt, HOLD_S)
        return self.q0.copy()

    def get_obs(self, f, f_true) -> np.ndarray:
        return np.concatenate([f.q_norm, f.qd_norm, f.margin]).astype(np.float32)

    def _get_rew(self, f, effort, terminated, obs, info) -> tuple[float, dict]:
        terms = {"reward_hold": -float(np.linalg.norm(f.q_norm - self.q0_norm)), "reward_effort": -0.1 * effort}
        return sum(terms.values()), terms

    def success(self, obs) -> bool:
        return bool(np.max(np.abs(obs[:7] - self.q0_norm)) < self.tolerance)


HOLD_ARGUMENTS = arguments.Arguments(
    arguments.HEAD, [Argument("tolerance", 0.01, "success: every joint this close (half ranges)", "float")],
    arguments.TAIL)


class HoldEnv(Cobot7Env):
    """Hold a pose (the test's new task)."""

    @arguments.takes(HOLD_ARGUMENTS)
    def __init__(self, values: dict):
        model = arguments.model(values)
        robot = arguments.arm(model, values)
        task = HoldTask(model, robot.dt, values["tolerance"], values["joint_limits"])
        super().__init__(robot, task, **arguments.render(values))


if HOLD_ID not in registry:
    register(id=HOLD_ID, entry_point=f"{__name__}:HoldEnv", max_episode_steps=int(HOLD_S * 100))


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_check_env_every_mode_two_plants(mode, plant):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(HOLD_ID, control=mode, plant=plant)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # any checker warning fails the test
        warnings.filterwarnings("ignore", message=".*infinity")  # unbounded Box: intended
        check_env(env.unwrapped, skip_render_check=True)
    _, info = env.reset(seed=0)
    assert env.action_space.shape == ((6,) if mode == "task" else (7,))
    assert info["is_success"] and info["reward_hold"] == 0.0  # at rest on the pose
    _, reward, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert reward == info["reward_hold"] + info["reward_effort"] and isinstance(info["is_success"], bool)
    env.close()


def test_the_arguments_are_the_shared_ones_and_its_own():
    import inspect

    params = list(inspect.signature(HoldEnv).parameters)
    assert params == [a.name for a in arguments.HEAD] + ["tolerance"] + [a.name for a in arguments.TAIL] + [
        a.name for a in arguments.NEWEST]  # appended, the shared arguments added since
    env = gym.make(HOLD_ID, control="residual", residual_fraction=0.3, payload_mass=1.5, tolerance=0.2)
    robot = env.unwrapped.robot
    assert (robot.config.control, robot.config.residual_fraction, robot.mismatch.payload_mass) == ("residual", 0.3, 1.5)
    assert env.unwrapped.task.tolerance == 0.2
    with pytest.raises(TypeError, match=r"HoldEnv.__init__\(\) got an unexpected keyword argument 'path'"):
        gym.make(HOLD_ID, path="line")


def _train_argv(mode: str, plant: str, out: Path, steps: int = 60) -> list[str]:
    # SAC on the generic default (no config has the ID), with a tiny buffer and warm-up
    return ["train", "--algo", "sac", "--env", HOLD_MODULE_ID, "--control", mode, "--steps", str(steps),
            "--out", str(out), "--no-progress", "--checkpoint-freq", str(steps),
            "--hyperparams", "learning_starts=30", "buffer_size=200", "batch_size=16",
            "policy_kwargs.net_arch=[16,16]", "--env-kwargs", f"plant={plant}", "max_episode_steps=20"]


def _check_run(out: Path, mode: str, plant: str, steps: int) -> None:
    from cobot7_agents import runs

    cfg = runs.read_yaml(out / runs.CONFIG)
    assert cfg["env_id"] == HOLD_MODULE_ID and cfg["config_file"] is None and cfg["policy"] == "MlpPolicy"
    assert cfg["env_kwargs"] == {"control": mode, "plant": plant, "max_episode_steps": 20}
    meta = json.loads((out / runs.META).read_text())
    assert meta["finished"] and meta["steps"] == steps and (out / runs.MODEL).is_file()
    monitor = (out / runs.MONITOR_DIR / "0.monitor.csv").read_text().splitlines()
    lengths = [int(row.split(",")[1]) for row in monitor[2:]]
    assert monitor[1] == "r,l,t,is_success" and lengths and max(lengths) <= 20 and sum(lengths) <= steps


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("mode", CONTROL_MODES)
@pytest.mark.slow  # trains
def test_cobot7_train_every_mode_two_plants(mode, plant, tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from cobot7_env.cli.app import main

    out = tmp_path / "run"
    assert main(_train_argv(mode, plant, out)) == 0, capsys.readouterr().err
    _check_run(out, mode, plant, 60)


@pytest.mark.slow  # trains
def test_cobot7_train_imports_the_task_module_in_a_fresh_process(tmp_path):
    """``--env module:ID`` imports the module that registers the ID (as ``gym.make`` does): the
    command trains an env no installed package registers."""
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-m", "cobot7_env.cli", *_train_argv("torque", "ideal", out, 40)],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    _check_run(out, "torque", "ideal", 40)


def test_the_contributing_docs_name_the_files_of_a_new_task():
    """CONTRIBUTING.md's "Adding a task" names the files the pieces above stand for (placeholders:
    their folder) and the names this test uses from them."""
    import re

    text = (ROOT / "CONTRIBUTING.md").read_text()
    section = text[text.index("## Adding a task"):text.index("\n## ", text.index("## Adding a task") + 1)]
    paths = set(re.findall(r"`((?:cobot7_env|agents|tests)/[\w/<>.]+)`", section))
    assert {"cobot7_env/tasks/<name>.py", "cobot7_env/envs/<name>.py", "cobot7_env/envs/__init__.py",
            "cobot7_env/tasks/interface.py", "cobot7_env/envs/arguments.py", Path(__file__).relative_to(ROOT).as_posix()} <= paths
    for path in paths:
        assert (ROOT / path.replace("<name>.py", "")).exists(), path
    for name in ("Task", "Reference", "reward_terms", "_get_rew", "has_success", "success(obs)", "arguments.takes",
                 "arguments.HEAD", "arguments.TAIL", "arguments.arm", "ENV_IDS", "cobot7 train --env module:ID"):
        assert f"`{name}" in section, name
