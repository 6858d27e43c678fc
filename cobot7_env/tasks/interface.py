"""`Task`: what an environment (:class:`cobot7_env.envs.core.Cobot7Env`) needs of a task.

The env owns the arm (plant, control mode, mismatch) and the episode's bookkeeping; the task owns
what the arm is asked to do: the start pose, the reference the control modes track, the
observation, the reward and, where there is one, the goal and the success test. Every step the env
measures :class:`~cobot7_env.tasks.features.Features` of the arm's state against ``task.reference``
and hands them to the task.

A new task on the existing arm is three pieces (``tests/envs/test_custom_task.py`` builds one
from scratch, trains it and checks it in every control mode):

1. its task module, ``cobot7_env/tasks/<name>.py``: a :class:`Task` subclass;
2. its env module, ``cobot7_env/envs/<name>.py``: a ``Cobot7Env`` subclass whose ``__init__``
   takes the shared arm, mismatch, plant and render arguments of
   :mod:`cobot7_env.envs.arguments` plus the task's own, and builds the arm and the task;
3. one registration, in ``cobot7_env/envs/__init__.py`` (``ENV_IDS`` and ``_SPECS``).

The agents need no more: an ID without a config entry trains with the generic default of
:func:`cobot7_agents.config.resolve` (policy from the observation space, ``is_success`` logged
where the task has a success test).
"""

from __future__ import annotations

import abc

import numpy as np
from gymnasium import spaces

from ..model.params import Model
from .base import DEFAULT_JOINT_LIMITS, Reference
from .features import Features


class Task(abc.ABC):
    """What :class:`~cobot7_env.envs.core.Cobot7Env` reads of a task (subclass it; the env refuses
    any other object).

    Attributes (a subclass sets the first two, as class or instance attributes):
        model: the nominal model; the arm's must be the same object.
        observation_space: the space of :meth:`get_obs` (a Box, or a Dict for a goal-conditioned task).
        joint_limits: ``"terminate"`` or ``"enforce"`` (:data:`~cobot7_env.tasks.base.JOINT_LIMITS`),
            the arm's: the env refuses a task that differs.
        reference: this episode's :class:`~cobot7_env.tasks.base.Reference`, set by :meth:`reset`:
            the joint reference (q, qd, qdd per tick) every control mode and the expert track, and
            the Cartesian one the features are measured against.
        goal: this episode's goal position (3,), m, base frame, or None (a task without one); the
            env renders a marker there.
        has_success: whether the task has a success test (:meth:`success`); the env then puts
            ``info["is_success"]`` in every reset and step info, and the agents log it.
    """

    model: Model
    observation_space: spaces.Space
    joint_limits: str = DEFAULT_JOINT_LIMITS
    reference: Reference | None = None
    goal: np.ndarray | None = None
    has_success: bool = False

    @property
    @abc.abstractmethod
    def reward_terms(self) -> tuple[str, ...]:
        """The names of the reward's terms, in order; each is in ``info`` as ``reward_<term>``
        (0.0 in the reset's info). A property or a class attribute."""

    @abc.abstractmethod
    def reset(self, rng: np.random.Generator) -> np.ndarray:
        """Choose this episode (its ``reference``, its ``goal``) with ``rng`` alone; returns the
        start configuration q0 (7,), rad, where the arm starts at rest."""

    @abc.abstractmethod
    def get_obs(self, f: Features, f_true: Features):
        """The observation (in ``observation_space``) from the measured features ``f``
        (observation noise included) and the true ones ``f_true``."""

    @abc.abstractmethod
    def _get_rew(self, f: Features, effort: float, terminated: bool, obs, info: dict) -> tuple[float, dict]:
        """(reward, reward_info) of a step: ``reward_info`` has ``reward_<term>`` for every term of
        ``reward_terms``, and they sum to the reward. ``f``: the true features; ``effort``: the
        step's mean((tau / tau_max)^2); ``info``: the env's step info so far. (MujocoEnv's name.)"""

    def extra_info(self, f: Features) -> dict:
        """Entries the task adds to (or overrides in) the env's info, from the true features."""
        return {}

    def success(self, obs) -> bool:
        """Whether the observation ``obs`` is a success; called only where ``has_success``."""
        raise NotImplementedError(f"{type(self).__name__} has no success test (has_success is False)")
