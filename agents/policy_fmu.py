"""``cobot7 fmu build --model policy --run RUN``: a trained run's policy as ``Cobot7Policy.fmu``
(:mod:`cobot7_env.export.fmu_policy`), its network the generated C of
:mod:`cobot7_agents.policy_c` and its env the run's own (env ID and kwargs of its config).

:func:`build_policy_fmu` is the command; :func:`policy_fmu_spec` the spec it builds (tests compile
and run it without zipping).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["build_policy_fmu", "policy_fmu_spec", "read_env", "DEFAULT_NAME"]

DEFAULT_NAME = "Cobot7Policy.fmu"
#: A run's env kwargs the FMU does not take (the env's episode length is the registered one).
NOT_THE_POLICY = ("max_episode_steps", "plant", "plant_options", "render_mode")


def read_env(env_id: str, env_kwargs: dict):
    """The :class:`cobot7_env.export.fmu_policy.PolicyEnv` of the env ``gym.make(env_id,
    **env_kwargs)``: its mode's packed constants, the features' constants, and what the FMU
    computes its reference from, the env's own: the cases' paths and start configurations
    (``paper_reference``'s), or Reach's start point and configuration, the task's model and the
    knot CLIK's options; an unsupported env is refused in one line."""
    import gymnasium as gym
    import numpy as np

    import cobot7_env.envs  # noqa: F401  (registers the IDs)
    from cobot7_env.export.fmu_policy import POLICY_CASES, REACH_ENV, PolicyEnv, unsupported
    from cobot7_env.export.fmu_policy_path import path_parameters
    from cobot7_env.motion.cases import paper_case, start_configuration
    from cobot7_env.motion.trajectory import TOOL_DOWN
    from cobot7_env.tasks.base import KNOT_DT_S, knot_clik_opts, reference_opts
    from cobot7_env.tasks.features import _consts
    from cobot7_env.tasks.reach import GOAL_REGION, START_POINT, ReachTask
    from cobot7_env.tasks.track import TrackTask, paper_reference, random_reference

    env = gym.make(env_id, **env_kwargs)
    try:
        base: Any = env.unwrapped  # a cobot7 env (checked below)
        task: Any = getattr(base, "task", None)  # a TrackTask or a ReachTask, checked below
        robot: Any = getattr(base, "robot", None)
        reach = isinstance(task, ReachTask) and env_id == REACH_ENV
        random = isinstance(task, TrackTask) and task.path == "random"
        if robot is None or not (reach or random or (isinstance(task, TrackTask) and task.path in POLICY_CASES)):
            path = f" (path {task.path!r})" if isinstance(task, TrackTask) else ""
            raise unsupported(f"env {env_id}{path}")
        if getattr(base, "obs_mode", "state") != "state":  # the FMU builds the state observation
            raise unsupported(f"env {env_id} with obs_mode {base.obs_mode!r}")
        if robot.mode.cfg is None:
            raise unsupported(f"env {env_id} in the {robot.control!r} mode")
        steps = env.spec.max_episode_steps if env.spec is not None else None
        random_path = None
        if reach:  # its reference is the tool down all along: ReachTask.reset's Trajectory
            start = start_configuration(task.model, "line")
            extra = {
                "goal": (GOAL_REGION[0] + GOAL_REGION[1]) / 2,
                "start": np.array(START_POINT, dtype=np.float64),
                "t_f": task.duration,
                "eta2": TOOL_DOWN.copy(),
            }
            episode = steps * robot.dt * robot.n_ticks if steps else task.duration
        elif random:  # the path is the FMU's parameters; their defaults: the env's first reset's (seed 0)
            start, ref = random_reference(task.model, np.random.default_rng(0), task.dt)
            solver: Any = ref.joint_solver  # tasks/base.py _JointSolver: its trajectory
            traj = solver.trajectory
            extra, episode = None, ref.t_f
            random_path = {
                "parameters": path_parameters(traj, start, traj.t_f),
                "t_f": traj.t_f,
                "eta2": TOOL_DOWN.copy(),
            }
        else:
            start, ref = paper_reference(task.model, task.path, task.dt)
            extra, episode = None, ref.t_f
        return PolicyEnv(
            env_id=env_id,
            control=robot.control,
            default_case="" if reach or random else task.path,
            dt=float(robot.dt),
            n_ticks=int(robot.n_ticks),
            obs_size=int(gym.spaces.flatdim(base.observation_space)),  # a Dict's flattened
            action_size=int(robot.action_size),
            cfg=np.array(robot.mode.cfg, dtype=np.float64),
            consts=np.array(_consts(task.model).packed, dtype=np.float64),
            ref_params=np.array(task.model.c_params(), dtype=np.float64),
            ref_clik_opts=np.array(knot_clik_opts(task.model), dtype=np.float64),
            ref_opts=reference_opts(task.model, KNOT_DT_S),
            paths={}
            if reach or random
            else {
                case: (paper_reference(task.model, case, task.dt)[0], paper_case(case)._c_path())
                for case in POLICY_CASES
            },
            start_q=np.array(start, dtype=np.float64),
            episode_s=float(episode),
            reach=extra,
            random=random_path,
        )
    finally:
        env.close()


def policy_fmu_spec(run_dir: str | Path, arg: str = "--run"):
    """(spec, actor, config) of the policy FMU of the run at ``run_dir``: the actor as
    :func:`cobot7_agents.actor.describe` reads it (a non-MLP policy: its one-line error)."""
    from cobot7_env.export.fmu_policy import policy_spec

    from .onnx_export import load_run, run_actor
    from .policy_c import generate

    cfg, model, vecnorm = load_run(run_dir, arg)
    actor = run_actor(cfg, model, vecnorm)
    # The run's env as it was made (its model, physics rate, control interface), less what is no
    # part of the policy: the episode's length, the plant and its engine, the rendering.
    kwargs = {k: v for k, v in cfg.get("env_kwargs", {}).items() if k not in NOT_THE_POLICY}
    env = read_env(cfg["env_id"], kwargs)
    network = generate(actor, f"Run {Path(run_dir).name}: {cfg['algo']} on {cfg['env_id']}.")
    return policy_spec(env, network, actor.obs_size, actor.action_size), actor, cfg


def build_policy_fmu(
    run_dir: str | Path, out: str | Path | None = None, fmi_version: int = 2, platforms="native"
) -> Path:
    """Build the run's policy FMU at ``out`` (default ``./Cobot7Policy.fmu``); returns its path."""
    from cobot7_env.export.fmu import build_fmu

    spec, _, _ = policy_fmu_spec(run_dir)
    return build_fmu(out if out is not None else DEFAULT_NAME, platforms=platforms, fmi_version=fmi_version, spec=spec)
