"""The policy FMU (issue 26 items 2 and 3): ``Cobot7Policy.fmu`` of tiny trained runs, in each
control mode, closed around the dynamics FMU (cobot7_env.experiments.cosim_policy, FMPy as the
master), against the Python env's episode on plant="fmu" from the same start: the env's own
torques tick by tick (recorded at its plant) and states, with the network in float64 on both
sides (the env fed ``Actor(obs, np.float64)``) and with SB3's float32 ``predict``; both
validators; the FMU's refusals; the CLI."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("fmpy")

from cobot7_env.errors import Cobot7ValueError

from .common import LINE, REACH

RANDOM = "cobot7/TrackRandom-v0"

#: Tiny runs on TrackLine, one per control mode (they need to act, not to be good).
PPO = {"n_steps": 64, "n_envs": 1, "batch_size": 64, "n_epochs": 1}
SAC = {"learning_starts": 50, "buffer_size": 500, "batch_size": 32, "train_freq": 4,
       "policy_kwargs": {"net_arch": [16, 16]}}
RUNS = {"residual": ("ppo", PPO), "task": ("ppo", PPO), "torque": ("sac", SAC), "reach": ("sac", SAC),
        "reach_residual": ("sac", SAC), "random_residual": ("sac", SAC)}


@pytest.fixture(scope="module")
def policy_fmus(tmp_path_factory, c_compiler):
    """{mode: (run dir, its Cobot7Policy.fmu)}."""
    from cobot7_agents.policy_fmu import build_policy_fmu
    from cobot7_agents.train import train

    root = tmp_path_factory.mktemp("policy_fmu")
    out = {}
    for mode, (algo, hp) in RUNS.items():
        env_id, control = {"reach": (REACH, "task"), "reach_residual": (REACH, "residual"),
                           "random_residual": (RANDOM, "residual")}.get(mode, (LINE, mode))
        run = train(algo, env_id, control=control, steps=128, seed=0, out=root / f"{algo}_{mode}", progress_bar=False,
                    hyperparams=hp, env_kwargs={"max_episode_steps": 50}, checkpoint_freq=10**6,
                    log=lambda *_: None)
        out[mode] = (run, build_policy_fmu(run, root / f"{mode}.fmu"))
    return out


def env_episode(run, case: str, float64: bool, ticks: int, plant_kwargs: dict | None = None):
    """The env's episode on plant="fmu" (with the env's mismatch arguments ``plant_kwargs``) under
    the run's policy: per tick the torques its plant got; per step the joint state, the
    observation, the action and info's position error; until ``ticks`` or the episode's end."""
    import gymnasium as gym

    from cobot7_agents import onnx_export as ox
    from cobot7_agents.actor import describe
    from cobot7_agents.bench import interface_kwargs

    cfg, model, vecnorm = ox.load_run(run)
    actor = describe(model, vecnorm)
    env_id = {"line": "cobot7/TrackLine-v0", "circle": "cobot7/TrackCircle-v0"}[case]
    env = gym.make(env_id, **interface_kwargs(cfg["env_kwargs"]), plant="fmu", **(plant_kwargs or {}))
    try:
        obs, info = env.reset(seed=0)
        robot = env.unwrapped.robot
        taus: list = []
        step = robot.plant.step
        robot.plant.step = lambda tau: (taus.append(np.array(tau, dtype=np.float64)), step(tau))[-1]
        q, observations, actions = [np.concatenate(robot.get_obs())], [obs], []
        errors = [info["position_error_m"]]
        while len(taus) < ticks:
            a = actor(obs[None], np.float64)[0] if float64 else ox.sb3_actions(model, vecnorm, [obs])[0]
            obs, _, terminated, _, info = env.step(a)
            errors.append(info["position_error_m"])
            q.append(np.concatenate([robot.q, robot.qd]))
            observations.append(obs)
            actions.append(np.clip(a, -1, 1))
            if terminated:
                break
        arrays = (taus, q, observations, actions, errors)
        return dict(zip(("tau", "x", "obs", "action", "error"), map(np.array, arrays)), n=robot.n_ticks)
    finally:
        env.close()


def _compare(run, fmu, case, float64):
    """The largest differences of the FMU loop and the env's episode: torques per tick; states,
    observations, actions and position errors per step."""
    from cobot7_env.experiments.cosim_policy import run_policy_loop
    from cobot7_env.export.fmu import ensure_fmu

    loop = run_policy_loop(case, fmu, ensure_fmu())
    env = env_episode(run, case, float64, len(loop["tau"]) - 1)
    n, ticks = env["n"], min(len(env["tau"]), len(loop["tau"]) - 1)
    assert ticks >= 4 * n  # at least four steps
    steps = ticks // n + 1
    at_steps = slice(0, ticks + 1, n)
    assert np.ptp(env["action"], axis=0).max() > 1e-6  # the policy acts (the actions change)
    x = np.concatenate([loop["q"], loop["qd"]], axis=1)[at_steps]
    return loop, {
        "tau": np.abs(env["tau"][:ticks] - loop["tau"][:ticks]).max(),
        "x": np.abs(env["x"][:steps] - x).max(),
        "obs": np.abs(env["obs"][:steps] - loop["observation"][at_steps]).max(),
        "obs0": np.abs(env["obs"][0] - loop["observation"][0]).max(),
        "action": np.abs(env["action"][: steps - 1] - loop["action"][at_steps][: steps - 1]).max(),
        "error": np.abs(env["error"][:steps] - loop["position_error"][at_steps]).max(),
    }


@pytest.mark.slow
@pytest.mark.parametrize("mode, case", [("residual", "line"), ("residual", "circle"), ("task", "line"),
                                        ("torque", "line")])
def test_the_fmu_loop_equals_the_env_with_a_float64_network(policy_fmus, mode, case):
    """The network in float64 on both sides: the same first observation to the bit, the same
    actions, torques and states to round-off (C's sums in another order than numpy's BLAS), the
    torques within 1e-9 N m; the later observations within 1e-12 (float32 numbers near zero
    resolve the states' round-off)."""
    _, d = _compare(*policy_fmus[mode], case, float64=True)
    assert d["obs"] < 1e-12 and d["obs0"] == 0.0, d
    assert d["action"] < 1e-12 and d["tau"] < 1e-9 and d["x"] < 1e-9 and d["error"] < 1e-12, d


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["residual", "task"])
def test_the_fmu_loop_equals_the_env_under_sb3_predict(policy_fmus, mode):
    """The env under SB3's float32 predict: torques within 1e-4 N m a tick, the position error
    within 1e-6 m at every step; the summary is the loop's errors."""
    from cobot7_env.experiments.cosim_policy import summarize

    loop, d = _compare(*policy_fmus[mode], "line", float64=False)
    assert 0 < d["action"] < 1e-5 and d["tau"] < 1e-4 and d["error"] < 1e-6, d
    summary = summarize(loop)
    assert summary["max_position_error_m"] == loop["position_error"].max() > 0
    assert summary["ticks"] == 3000 and summary["stopped"] is None


@pytest.fixture(scope="module")
def policy_fmu3(policy_fmus, tmp_path_factory):
    """The residual run's policy FMU as FMI 3.0."""
    from cobot7_agents.policy_fmu import build_policy_fmu

    return build_policy_fmu(policy_fmus["residual"][0], tmp_path_factory.mktemp("fmi3") / "Cobot7Policy.fmu",
                            fmi_version=3)


@pytest.mark.slow
@pytest.mark.parametrize("ticks", [1, 57])  # the first tick alone; into an action step's hold
def test_the_c_timing_host_replays_the_loop(policy_fmus, c_compiler, tmp_path, ticks):
    """fmu/tests_c/time_policy.c (benchmarks/bench_policy.py's C host), fed the FMPy loop's joint
    states, times every tick and ends on the loop's torques of its last tick, to the bit."""
    from fmpy import extract, read_model_description

    from cobot7_env.experiments.cosim_policy import run_policy_loop
    from cobot7_env.export import fmu as fmu_tools

    fmu = policy_fmus["residual"][1]
    loop = run_policy_loop("line", fmu, fmu_tools.ensure_fmu())
    np.concatenate([loop["q"], loop["qd"]], axis=1)[:ticks].tofile(tmp_path / "x.bin")
    exe = tmp_path / "time_policy"
    subprocess.run([c_compiler, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I",
                    str(fmu_tools.fmi_headers_dir()), str(fmu_tools.FMU_DIR / "tests_c" / "time_policy.c"),
                    "-o", str(exe), "-ldl"], check=True)
    vr = {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}
    unzipped = extract(str(fmu), unzipdir=str(tmp_path / "unzipped"))
    out = subprocess.run([str(exe), unzipped, str(tmp_path / "x.bin"), str(ticks), str(vr["q_meas[1]"]),
                          str(vr["tau[1]"]), f"{vr['case']}=0"], capture_output=True, text=True, timeout=60,
                         check=True).stdout.splitlines()
    assert [line.split()[:2] for line in out[:-1]] == [["tick", str(k)] for k in range(ticks)]
    assert all(float(line.split()[2]) >= 0 for line in out[:-1])
    assert [float(x) for x in out[-1].split()[1:]] == loop["tau"][ticks - 1].tolist()


@pytest.mark.slow
def test_the_validators_are_clean(policy_fmus, policy_fmu3):
    from fmpy.validation import validate_fmu

    for path in (policy_fmus["residual"][1], policy_fmu3, policy_fmus["reach_residual"][1],
                 policy_fmus["random_residual"][1]):
        assert validate_fmu(str(path)) == []
        exe = shutil.which("fmutool", path=str(Path(sys.executable).parent)) or "fmutool"
        proc = subprocess.run([exe, "-input", str(path), "-check"], capture_output=True, text=True, timeout=120,
                              check=False)  # the log says what failed
        log = proc.stdout + proc.stderr
        assert "No semantic error" in log, log


@pytest.mark.slow
def test_the_fmu_refuses_what_the_policy_was_not_trained_for(policy_fmus):
    from fmpy.fmi1 import FMICallException

    from cobot7_env.experiments.cosim_fmus import Slave

    fmu = policy_fmus["residual"][1]
    for name, value in (("case", 2.0), ("case", 0.5), ("step_size", 2e-3)):
        s = Slave(fmu, "policy")
        try:
            with pytest.raises(FMICallException):
                s.fmu.setReal(s.refs(name), [value])
        finally:
            s.close()
    s = Slave(fmu, "policy")
    try:
        s.start({})
        with pytest.raises(FMICallException):
            s.fmu.doStep(0.0, 1.5e-3)  # not a whole number of ticks
    finally:
        s.close()


@pytest.mark.parametrize("env_id", ["cobot7/TrackLine-v0", "cobot7/Reach-v0"])
def test_an_unsupported_env_is_refused_in_one_line(env_id):
    from cobot7_agents.policy_fmu import read_env

    with pytest.raises(Cobot7ValueError, match=r"^policy FMU: env cobot7/\w+-v0 with obs_mode 'rgb': not supported; "
                       r"supported: the envs cobot7/TrackLine-v0, cobot7/TrackCircle-v0 .*, cobot7/TrackRandom-v0 "
                       r"\(its path as parameters\) and cobot7/Reach-v0, in the torque, residual and task "
                       r"modes$") as info:
        read_env(env_id, {"obs_mode": "rgb", "image_size": 16})
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("argv, message", [
    (["fmu", "build", "--run", "x"], "cobot7 fmu: error: --run: goes with --model policy"),
    (["fmu", "build", "--model", "policy"], "cobot7 fmu: error: --run: goes with --model policy"),
    (["cosim", "--case", "line", "--policy", "x"], "cobot7 cosim: error: --policy: needs --fmus"),
])
def test_the_cli_refuses_a_policy_flag_out_of_place(argv, message, capsys):
    from cobot7_env.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1, err


@pytest.mark.slow
def test_an_fmu_state_restored_gives_the_same_ticks(policy_fmus):
    """The mode's state (the held action, the task mode's CLIK reference) is part of the FMU state:
    after a snapshot mid-step, the ticks that follow are the same bits the second time."""
    from cobot7_env.experiments.cosim_fmus import Slave, _vector
    from cobot7_env.model.params import Model
    from cobot7_env.motion.cases import start_configuration

    s = Slave(policy_fmus["task"][1], "policy")
    try:
        s.start({})
        u, out = s.refs(*_vector("q_meas"), *_vector("qd_meas")), s.refs(*_vector("tau"), *_vector("action", 6))
        x = np.concatenate([start_configuration(Model.default(), "line"), np.zeros(7)])
        rng = np.random.default_rng(0)

        def ticks(k0, n):
            got = []
            for k in range(k0, k0 + n):
                s.fmu.setReal(u, list(x + 1e-3 * np.sin(k + np.arange(14))))
                got.append(s.fmu.getReal(out))
                s.fmu.doStep(k * 1e-3, 1e-3)
            return np.array(got)

        ticks(0, 15 + int(rng.integers(0, 5)))
        k0 = int(round(s.fmu.getReal(s.refs("time"))[0] / 1e-3))
        state = s.fmu.getFMUstate()
        first = ticks(k0, 25)
        s.fmu.setFMUstate(state)
        again = ticks(k0, 25)
        s.fmu.freeFMUstate(state)
    finally:
        s.close()
    assert np.ptp(first[:, 7:], axis=0).max() > 0  # a new action within the ticks
    assert np.array_equal(first, again)


@pytest.mark.slow
def test_cosim_policy_cli_writes_the_loop_summary(policy_fmus, tmp_path, capsys):
    """`cobot7 cosim --fmus --policy RUN`: builds the run's FMU, runs the loop, and its summary.json
    is the loop's of the FMU built by hand (the same run: the same GUID)."""
    import json

    from cobot7_env.cli import main
    from cobot7_env.experiments.cosim_policy import run_policy_loop, summarize
    from cobot7_env.export.fmu import ensure_fmu, fmu_guid

    run, fmu = policy_fmus["residual"]
    assert main(["cosim", "--fmus", "--policy", str(run), "--case", "circle", "--out", str(tmp_path)]) == 0
    assert "max_position_error_m" in capsys.readouterr().out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["meta"]["guids"]["policy"] == fmu_guid(fmu)
    assert summary["circle"] == summarize(run_policy_loop("circle", fmu, ensure_fmu()))


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["reach", "reach_residual"])
def test_reach_the_final_error_of_20_goals_equals_the_envs(policy_fmus, mode):
    """Reach (task mode), the FMU's goal parameter set to each of 20 goals the env draws: the final
    position error to the goal equals the env's episode on plant="fmu" under SB3's predict within
    1e-6 m; with the network in float64 on both sides the first observations are the same bits,
    the later ones within 1e-12 (the two sides' sums of the network and of the tip velocity
    J[:3] qd, BLAS against C, differ in order: the states differ by round-off, which a float32
    observation near zero resolves)."""
    import gymnasium as gym

    from cobot7_agents import onnx_export as ox
    from cobot7_agents.actor import describe
    from cobot7_agents.bench import interface_kwargs
    from cobot7_env.experiments.cosim_policy import run_policy_loop
    from cobot7_env.export.fmu import ensure_fmu

    run, fmu = policy_fmus[mode]
    cfg, model, vecnorm = ox.load_run(run)
    actor = describe(model, vecnorm)
    env = gym.make(REACH, **interface_kwargs(cfg["env_kwargs"]), plant="fmu")
    finals, n = [], env.unwrapped.robot.n_ticks
    try:
        for seed in range(20):
            obs, _ = env.reset(seed=seed)
            loop = run_policy_loop(None, fmu, ensure_fmu(), goal=env.unwrapped.task.goal)
            float64, steps, done, info = seed < 2, 0, False, {}
            while not done:
                flat = ox.flatten(actor.layout, [obs])
                if float64:  # the same bits at the start; then the states' round-off (below)
                    got = loop["observation"][steps * n]
                    assert np.array_equal(flat[0], got) if steps == 0 else np.abs(flat[0] - got).max() < 1e-12
                a = actor(flat, np.float64)[0] if float64 else ox.sb3_actions(model, vecnorm, [obs])[0]
                obs, _, terminated, truncated, info = env.step(a)
                steps, done = steps + 1, terminated or truncated
            assert truncated and steps * n == len(loop["tau"]) - 1  # the whole episode, both sides
            finals.append((info["position_error_m"], loop["position_error"][-1]))
    finally:
        env.close()
    env_err, fmu_err = np.array(finals).T
    assert np.ptp(env_err) > 1e-3  # 20 different goals, 20 different final errors
    np.testing.assert_allclose(fmu_err, env_err, atol=1e-6, rtol=0)


def _drawn_episode(run, seed: int):
    """The Reach or TrackRandom env's episode on plant="fmu" from reset seed ``seed`` under the
    run's policy in float64: its task (the goal, or the reference drawn), the torques its plant got
    per tick and its first observation (flattened)."""
    import gymnasium as gym

    from cobot7_agents import onnx_export as ox
    from cobot7_agents.actor import describe
    from cobot7_agents.bench import interface_kwargs

    cfg, model, vecnorm = ox.load_run(run)
    actor = describe(model, vecnorm)
    env = gym.make(cfg["env_id"], **interface_kwargs(cfg["env_kwargs"]), plant="fmu")
    try:
        obs, _ = env.reset(seed=seed)
        robot, taus = env.unwrapped.robot, []
        step = robot.plant.step
        robot.plant.step = lambda tau: (taus.append(np.array(tau, dtype=np.float64)), step(tau))[-1]
        first, done = ox.flatten(actor.layout, [obs])[0], False
        while not done:
            obs, _, terminated, truncated, _ = env.step(actor(ox.flatten(actor.layout, [obs]), np.float64)[0])
            done = terminated or truncated
        return env.unwrapped.task, np.array(taus), first
    finally:
        env.close()


@pytest.mark.slow
def test_reach_residual_loop_equals_the_env_with_a_float64_network(policy_fmus):
    """Reach in the residual mode: the FMU computes the CLIK reference to its goal parameter (csrc/c7ref.c,
    the env's) and its computed torque follows it; with the network in float64 on both sides the
    torques of the whole episode equal the env's within 1e-9 N m a tick, for three goals."""
    from cobot7_env.experiments.cosim_policy import run_policy_loop
    from cobot7_env.export.fmu import ensure_fmu

    run, fmu = policy_fmus["reach_residual"]
    for seed in range(3):
        task, taus, first = _drawn_episode(run, seed)
        loop = run_policy_loop(None, fmu, ensure_fmu(), goal=task.goal)
        assert len(taus) == len(loop["tau"]) - 1 and np.array_equal(loop["observation"][0], first)
        assert np.abs(taus).max() > 1.0 and np.ptp(loop["action"], axis=0).max() > 1e-6  # it moves, it acts
        assert np.abs(taus - loop["tau"][:-1]).max() < 1e-9, seed


@pytest.mark.slow
def test_random_track_loops_equal_the_env_with_a_float64_network(policy_fmus):
    """TrackRandom in the residual mode: the FMU's path parameters set to the path and start the env
    draws (path_parameters), three resets (two lines, an arc): the first observation the same bits, the torques of the
    env's episode within 1e-9 N m a tick (the FMU computes the env's reference from them)."""
    from cobot7_env.experiments.cosim_policy import run_policy_loop
    from cobot7_env.export.fmu import ensure_fmu
    from cobot7_env.export.fmu_policy_path import path_parameters
    from cobot7_env.tasks.track import RANDOM_DURATION_S

    run, fmu = policy_fmus["random_residual"]
    kinds = set()
    for seed in (0, 1, 3):
        task, taus, first = _drawn_episode(run, seed)
        solver = task.reference.joint_solver
        params = path_parameters(solver.trajectory, solver.q0, RANDOM_DURATION_S)
        kinds.add(params["path_kind"])
        loop = run_policy_loop(None, fmu, ensure_fmu(), path=params)
        m = len(taus)  # the env's episode ends early where this untrained policy meets a joint limit
        assert len(loop["tau"]) == 4001 and 400 <= m <= 4000 and np.array_equal(loop["observation"][0], first)
        assert np.ptp(loop["action"][:m], axis=0).max() > 1e-6
        assert np.abs(taus - loop["tau"][:m]).max() < 1e-9, seed
    assert kinds == {0.0, 1.0}  # a line and an arc among them


def _logged_slave(fmu):
    """An instantiated FMPy slave of ``fmu`` whose log messages go into a list: (slave, value
    references by name, the messages)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    md = read_model_description(str(fmu))
    messages: list = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda c, n, s, cat, m: messages.append(m.decode()))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="Cobot7Policy",
                      instanceName="policy")
    slave.instantiate(callbacks=cb)
    slave.callbacks_kept = cb  # the logger must outlive the instance
    return slave, {v.name: v.valueReference for v in md.modelVariables}, messages


@pytest.mark.slow
def test_random_track_path_parameters_are_validated(policy_fmus):
    """path_kind outside {0, 1} is refused by fmi2SetReal; an arc whose axes are not orthonormal by
    fmi2ExitInitializationMode, naming the path."""
    from fmpy.fmi1 import FMICallException

    slave, vr, messages = _logged_slave(policy_fmus["random_residual"][1])
    try:
        slave.setupExperiment(startTime=0.0)
        with pytest.raises(FMICallException):
            slave.setReal([vr["path_kind"]], [2.0])
        assert any("path_kind (0: a line, 1: an arc)" in m for m in messages), messages
        slave.reset()  # out of the error state
        slave.setupExperiment(startTime=0.0)
        slave.setReal([vr["path_kind"], vr["arc_radius"], vr["arc_e1[1]"], vr["arc_e1[2]"], vr["arc_u[1]"],
                       vr["arc_u[2]"], vr["arc_sweep"]], [1.0, 0.05, 1.0, 0.0, 1.0, 0.0, 2.0])  # e1 = u
        slave.enterInitializationMode()
        with pytest.raises(FMICallException):
            slave.exitInitializationMode()
        assert any("the policy's reference to the path parameters' arc failed (c7 error 33" in m for m in messages), \
            messages
    finally:
        slave.freeInstance()  # an instance in the error state is terminated already (the FMI rule)


@pytest.mark.slow
def test_a_goal_clik_cannot_reach_is_an_error_naming_it(policy_fmus):
    """A Reach residual FMU whose goal's CLIK reference fails (beyond the arm's reach) refuses
    fmi2ExitInitializationMode with a message naming the goal (the instance in the error state, as
    after any Error); after fmi2Reset a reachable goal initializes it."""
    from fmpy.fmi1 import FMICallException

    slave, vr, messages = _logged_slave(policy_fmus["reach_residual"][1])
    goals = [vr[f"goal[{i}]"] for i in (1, 2, 3)]
    try:
        slave.setupExperiment(startTime=0.0)
        slave.setReal(goals, [1.5, -0.3, 0.4])  # 1.6 m from the base: beyond the reach sphere
        slave.enterInitializationMode()
        with pytest.raises(FMICallException):
            slave.exitInitializationMode()
        assert any("the policy's reference to the goal (1.5, -0.3, 0.4) m failed" in m for m in messages), messages
        slave.reset()
        slave.setupExperiment(startTime=0.0)
        slave.setReal(goals, [0.35, -0.3, 0.3])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        assert slave.getReal([vr["tau[1]"]])[0] != 0.0
    finally:
        slave.terminate()
        slave.freeInstance()


@pytest.mark.slow
def test_the_fmi3_policy_fmu_gives_the_fmi2_ones_torques(policy_fmus, policy_fmu3):
    """The FMI 3.0 build (FMPy's FMU3Slave, arrays) around the FMI 2.0 dynamics FMU: the FMI 2.0
    policy FMU's loop to the bit (one model.c behind both wrappers)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    from cobot7_env.experiments.cosim_fmus import Slave, _vector
    from cobot7_env.experiments.cosim_policy import run_policy_loop
    from cobot7_env.export.fmu import ensure_fmu
    from cobot7_env.model.params import Model
    from cobot7_env.motion.cases import start_configuration

    want = run_policy_loop("line", policy_fmus["residual"][1], ensure_fmu())
    md = read_model_description(str(policy_fmu3))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    pol = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(policy_fmu3)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="policy")
    pol.instantiate()
    arm = Slave(ensure_fmu(), "arm")
    try:
        pol.setFloat64([vr["case"]], [0.0])
        pol.enterInitializationMode(startTime=0.0)
        pol.exitInitializationMode()
        arm.start({**dict(zip(_vector("q0"), start_configuration(Model.default(), "line"))), "step_size": 1e-3})
        y, tau_in = arm.refs(*_vector("q"), *_vector("qd")), arm.refs(*_vector("tau"))
        taus = []
        for k in range(len(want["tau"])):
            pol.setFloat64([vr["q_meas"], vr["qd_meas"]], arm.fmu.getReal(y))
            taus.append(pol.getFloat64([vr["tau"]], 7))
            if k < len(want["tau"]) - 1:
                arm.fmu.setReal(tau_in, taus[-1])
                arm.fmu.doStep(k * 1e-3, 1e-3)
                pol.doStep(k * 1e-3, 1e-3)
    finally:
        pol.terminate()
        pol.freeInstance()
        arm.close()
    assert np.array_equal(np.array(taus), want["tau"])


@pytest.mark.slow
def test_the_policy_fmus_lifetime_rules_are_the_other_fmus(policy_fmus, tmp_path):
    """tests/export/test_fmu_lifetime.py's driver (fmu/tests_c/lifetime.c) on the policy FMU's
    sources, under AddressSanitizer: every entry point after FreeInstance is an Error that reads no
    freed memory and tells the logger; the FMU states left to an instance are freed with it."""
    import re
    import subprocess

    from cobot7_agents.policy_fmu import policy_fmu_spec
    from cobot7_env.export import fmu as fmu_tools

    from ..export.test_fmu_lifetime import DRIVER, NO_INSTANCE, _asan_compiler, lines, run

    spec, _, _ = policy_fmu_spec(policy_fmus["task"][0])
    src = tmp_path / "sources"
    fmu_tools.write_sources(src, fmi_version=2, spec=spec)
    shutil.copy(fmu_tools.SRC_DIR / "fmi3Functions.c", src / "fmi3Functions.c")  # one config.h serves both
    exe = tmp_path / "lifetime"
    cmd = [_asan_compiler(), "-std=c99", "-g", "-O1", "-fsanitize=address", "-fno-omit-frame-pointer", "-Wall",
           "-Wextra", "-Werror", "-I", str(src), "-I", str(fmu_tools.fmi_headers_dir()), str(DRIVER),
           *map(str, sorted(src.glob("*.c"))), "-o", str(exe), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)  # the code is read below
    assert proc.returncode == 0, proc.stderr
    out = lines(run(exe, "after-free"))
    calls = [(call.split("(")[0], status) for call, status in out if call.startswith("fmi")]
    for v in (2, 3):
        header = (fmu_tools.fmi_headers_dir() / f"fmi{v}Functions.h").read_text(encoding="ascii")
        declared = set(re.findall(rf"FMI{v}_Export\s+fmi{v}\w+TYPE\s+(fmi{v}\w+)\s*;", header))
        assert {call for call, _ in calls if call.startswith(f"fmi{v}")} == declared - NO_INSTANCE - {
            f"fmi{v}FreeInstance"}
    assert {status for _, status in calls} == {3}
    assert dict(out)["freed_messages"] == len(calls) + 2 and dict(out)["failures"] == 0  # one interface
    cycles = dict(lines(run(exe, "cycles", "20")))
    assert cycles["cycles"] == 20 and cycles["fds_after"] == cycles["fds_before"]
