"""The FMU of a trained policy, ``Cobot7Policy`` (Co-Simulation, FMI 2.0 or 3.0): its spec is made
per run (:func:`policy_spec`) from the env the policy was trained on and its network as C
(:mod:`cobot7_agents.policy_c` writes it; ``cobot7 fmu build --model policy --run RUN`` puts the
two together). The C model is ``fmu/Cobot7Policy/model.c`` over the C the env itself runs: the
control modes (csrc/c7mode.c, with c7ctrl.c, c7clik.c, c7plant.c, c7dyn.c) and the features
(csrc/c7task.c, c7geom.h).

Inputs the measured ``q_meas``, ``qd_meas``; outputs the joint torques ``tau`` at every tick, the
held ``action``, the ``observation`` and ``position_error``; parameters ``case`` (0: line, 1:
circle; Track), the path (TrackRandom: :mod:`.fmu_policy_path`) or ``goal`` (Reach), and
``step_size`` (the env's tick, fixed). Supported: the Track envs of the paper's two cases
(TrackLine, TrackCircle), TrackRandom and Reach, in every control mode, with the state observation.
The FMU computes its reference at initialisation (fmi2ExitInitializationMode; again only if the
parameters change, e.g. with an FMU state) with the C the env calls: csrc/c7ref.c
c7_task_reference (tasks/base.py make_reference: the knot CLIK and the quintic Hermite) and
c7ctrl.c c7_path_sample, from the case's path and start configuration (``tasks.track.paper_reference``'s), the
path parameters, or the line from the env's start point to the goal (``ReachTask.reset``'s), packed into config.h
by :func:`cobot7_agents.policy_fmu.read_env`: the FMU's reference is the env's to the bit by
construction. The joint reference is computed where the mode reads it (residual); a goal whose
CLIK reference fails (beyond the reach, leaving the joint limits) is an Error of
fmi2ExitInitializationMode naming the goal. The FMU adds no noise: the run's mismatch (payload,
friction, noise, delay) is the plant's business, not the policy's.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..errors import Cobot7ValueError
from ..model.params import N_JOINTS, Model
from .fmu_controller import _vector, measured_rows, position_error_row
from .fmu_policy_path import RANDOM_ENV, path_rows
from .fmu_spec import FmuSpec
from .fmu_variables import Variable, fmt_num, time_row

POLICY_IDENTIFIER = "Cobot7Policy"
#: The parameter ``case``'s values: the paper's cases.
POLICY_CASES = ("line", "circle")
#: The envs the policy FMU supports (their task builds the observation model.c builds), and Reach.
SUPPORTED_ENVS = ("cobot7/TrackLine-v0", "cobot7/TrackCircle-v0")
REACH_ENV = "cobot7/Reach-v0"


def _macro(name: str, values) -> list[str]:
    from .fmu_config import c_initializer

    items = [fmt_num(v) for v in np.asarray(values, np.float64).ravel()]
    return [f"#define N_{name} {len(items)}", f"#define {name} {{" + c_initializer(items) + "}"]


def unsupported(what: str) -> Cobot7ValueError:
    """The one-line refusal of an env (or mode) the policy FMU does not support."""
    return Cobot7ValueError(
        f"policy FMU: {what}: not supported; supported: the envs {', '.join(SUPPORTED_ENVS)} "
        f"(the Track task on the paper's line and circle), {RANDOM_ENV} (its path as parameters) and "
        f"{REACH_ENV}, in the torque, residual and task modes"
    )


@dataclasses.dataclass(frozen=True)
class PolicyEnv:
    """What the FMU takes of the env a policy was trained on (read by
    :func:`cobot7_agents.policy_fmu.read_env`, above the envs' layer): its control mode's packed
    constants (``cfg``, c7mode.h), the features' joint constants (``consts``, c7task.h), its tick
    and ticks per action, the sizes, and what its reference is computed from (csrc/c7ref.h):
    ``ref_params`` (the task's model, c7dyn.h), ``ref_clik_opts`` (the knot CLIK's options,
    c7clik.h), ``ref_opts`` (c7ref.h's) and ``paths``: ``{case: (q0, packed path)}`` of
    :data:`POLICY_CASES` (Track; ``Trajectory._c_path``), or Reach's ``reach["start"]`` point with
    :attr:`start_q`."""

    env_id: str
    control: str
    default_case: str
    dt: float
    n_ticks: int
    obs_size: int
    action_size: int
    cfg: np.ndarray
    consts: np.ndarray
    ref_params: np.ndarray
    ref_clik_opts: np.ndarray
    ref_opts: np.ndarray
    paths: dict[str, tuple[np.ndarray, np.ndarray]]  # Track; empty for Reach
    start_q: np.ndarray  # the env's start configuration (the default case's), rad
    episode_s: float  # the env's episode (the stop time), s
    reach: dict | None = None  # Reach: {"goal" (the default), "start", "t_f" (its reference's), "eta2" (tool down)}
    random: dict | None = None  # TrackRandom: {"parameters" (the defaults), "t_f", "eta2" (the tool down)}


def _rows(env: PolicyEnv) -> list[dict]:
    out: dict[str, Any] = dict(variability="continuous", initial="calculated")
    par: dict[str, Any] = dict(variability="fixed", initial="exact")
    rows: list[dict[str, Any]] = [time_row(), *measured_rows(env.start_q, " (start: the env's start configuration)")]
    rows += _vector(
        "tau",
        "tau",
        N_JOINTS,
        "output",
        "N.m",
        f"joint {{i}} torque of the {env.control} mode at this tick, saturated at tau_max",
        **out,
    )
    rows += _vector(
        "action",
        "action",
        env.action_size,
        "output",
        "",
        f"the policy's action {{i}} held over the step ({env.n_ticks} ticks), clipped to [-1, 1]",
        **out,
    )
    rows.append(position_error_row())
    rows += _vector(
        "observation",
        "observation",
        env.obs_size,
        "output",
        "",
        "observation {i} of the measured "
        "state at this tick, as the env builds it (float32 numbers; the network reads it at the action "
        "ticks)",
        **out,
    )
    if env.reach is not None:
        rows += _vector(
            "goal",
            "goal",
            3,
            "parameter",
            "m",
            "the goal position (x, y, z), base frame (the env draws it inside GOAL_REGION)",
            starts=env.reach["goal"],
            **par,
        )
    if env.random is not None:
        rows += path_rows(env.random["parameters"], **par)
    cases = ", ".join(f"{k}: {c}" for k, c in enumerate(POLICY_CASES))
    rows += (
        []
        if env.reach is not None or env.random is not None
        else [
            dict(
                name="case",
                c_name="path_case",
                causality="parameter",
                unit="",
                start=float(POLICY_CASES.index(env.default_case)),
                min=0.0,
                max=float(len(POLICY_CASES) - 1),
                group="path_case",
                description=f"the reference ({cases}: the paper's cases)",
                **par,
            )
        ]
    )
    rows.append(
        dict(
            name="step_size",
            c_name="step_size",
            causality="parameter",
            unit="s",
            start=env.dt,
            min=env.dt,
            max=env.dt,
            group="step_size",
            description="the env's physics tick (fixed: the policy acts every action step of the env's ticks)",
            **par,
        )
    )
    return rows


def _depends(v: Variable, vs: list[Variable]) -> list[str]:
    """tau, the action and the observation depend on both inputs, position_error on q_meas."""
    q = [u.name for u in vs if u.group == "q_meas"]
    if v.group in ("tau", "action", "observation"):
        return q + [u.name for u in vs if u.group == "qd_meas"]
    return q if v.group == "position_error" else []


def policy_spec(env: PolicyEnv, network_c: str, obs_size: int, action_size: int) -> FmuSpec:
    """The spec of the policy FMU of ``env`` with the network ``network_c`` (C defining
    ``c7_policy_act`` of ``obs_size`` observations and ``action_size`` actions)."""
    from ..model._core import _c7

    MODE_NST = _c7.MODE_NST

    if obs_size != env.obs_size or action_size != env.action_size:
        raise Cobot7ValueError(
            f"policy FMU: the network takes {obs_size} observations and gives {action_size} actions; the env "
            f"{env.env_id} in the {env.control!r} mode has {env.obs_size} and {env.action_size}"
        )
    rows = _rows(env)
    cases = ", ".join(f"{k}: {c}" for k, c in enumerate(POLICY_CASES))

    def config_lines(model: Model) -> list[str]:
        return [
            f"/* The env {env.env_id}, {env.control} mode: sizes, tick, action rate. */",
            f"#define POLICY_OBS_SIZE {obs_size}",
            f"#define POLICY_ACTION_SIZE {action_size}",
            f"#define POLICY_N_TICKS {env.n_ticks}",
            f"#define POLICY_DT {fmt_num(env.dt)}",
            f"#define POLICY_N_CASES {len(POLICY_CASES)}",
            f'#define POLICY_CASES_TEXT "case ({cases})"',
            f"#define N_POLICY_STATE {MODE_NST}",
            "/* envs/modes.py ControlMode.pack: the mode's constants (c7mode.h cfg). */",
            *_macro("POLICY_MODE_CFG", env.cfg),
            "/* tasks/features.py _Consts.packed: the features' joint constants (c7task.h). */",
            *_macro("POLICY_FEAT_CONSTS", env.consts),
            f"#define POLICY_REACH {int(env.reach is not None)}",
            f"#define POLICY_RANDOM {int(env.random is not None)}",
            "/* The reference (csrc/c7ref.h): the task's model, the knot CLIK's options, c7ref.h's. */",
            *_macro("POLICY_REF_PARAMS", env.ref_params),
            *_macro("POLICY_REF_CLIK_OPTS", env.ref_clik_opts),
            *_macro("POLICY_REF_OPTS", env.ref_opts),
            *(
                [
                    "/* Reach: its reference's line from the start point, duration (the phase) and",
                    " * orientation (the tool down), from the env's start configuration. */",
                    "#define POLICY_REACH_START {" + ", ".join(fmt_num(x) for x in env.reach["start"]) + "}",
                    f"#define POLICY_REACH_T_F {fmt_num(env.reach['t_f'])}",
                    "#define POLICY_TOOL_DOWN {" + ", ".join(fmt_num(x) for x in env.reach["eta2"]) + "}",
                    "#define POLICY_REACH_Q0 {" + ", ".join(fmt_num(x) for x in env.start_q) + "}",
                ]
                if env.reach is not None
                else [
                    "/* TrackRandom: its duration and the tool down (the path is the parameters). */",
                    f"#define POLICY_RANDOM_T_F {fmt_num(env.random['t_f'])}",
                    "#define POLICY_TOOL_DOWN {" + ", ".join(fmt_num(x) for x in env.random["eta2"]) + "}",
                ]
                if env.random is not None
                else [
                    "/* Track: each case's path (Trajectory._c_path) and start configuration. */",
                    *_macro("POLICY_CASE_PATHS", [env.paths[case][1] for case in POLICY_CASES]),
                    *_macro("POLICY_CASE_Q0", [env.paths[case][0] for case in POLICY_CASES]),
                ]
            ),
            "",
        ]

    generated = [("c7policy_net.c", network_c)]

    return FmuSpec(
        identifier=POLICY_IDENTIFIER,
        description=f"A trained policy of {env.env_id} ({env.control} mode) for the cobot7 arm: the env's "
        "observation, the network, the control mode's torque at every tick",
        variables=lambda model: [Variable(vr=k, **row) for k, row in enumerate(rows)],
        sources=(
            "model.c",
            "reference.c",
            *(name for name, _ in generated),
            "c7mode.c",
            "c7ref.c",
            "c7task.c",
            "c7ctrl.c",
            "c7clik.c",
            "c7plant.c",
            "c7dyn.c",
        ),
        headers=(
            "discrete.h",
            "c7policy.h",
            "reference.h",
            "c7mode.h",
            "c7ref.h",
            "c7task.h",
            "c7ctrl.h",
            "c7clik.h",
            "c7plant.h",
            "c7dyn.h",
            "c7geom.h",
        ),
        depends=_depends,
        config_lines=config_lines,
        stop_time=float(env.episode_s),
        nx=0,
        model_exchange=False,
        directional_derivatives=False,
        fmi_versions=(2, 3),
        model_data_fields=(f"double st[{MODE_NST}];", f"double next[{MODE_NST}];", "double next_tick;"),
        generated_sources=tuple(generated),
    )


__all__ = [
    "POLICY_IDENTIFIER",
    "POLICY_CASES",
    "SUPPORTED_ENVS",
    "REACH_ENV",
    "PolicyEnv",
    "policy_spec",
    "unsupported",
]
