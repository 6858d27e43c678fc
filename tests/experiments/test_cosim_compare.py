"""``cobot7 cosim --fmus --policy RUN --compare [--mismatch]`` (issue 26 item 4): the paper's
controller FMU and a policy FMU on the same dynamics FMU with the same mismatch parameters. The
table's figures equal each controller's single run through its own command
(``run_cosim_fmus``, ``run_cosim_policy``); the policy's row equals the Python env's episode on
plant="fmu" under the same mismatch (the env's own FMU plant sets the payload and friction)
within item 3's 1e-6 m; the mismatch reaches the dynamics FMU (the controller's error grows by
orders of magnitude under it)."""
from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("fmpy")

from cobot7_env.cli import main
from cobot7_env.errors import Cobot7ValueError
from cobot7_env.experiments.cosim_compare import markdown, run_cosim_compare
from cobot7_env.experiments.cosim_fmus import arm_parameters, run_cosim_fmus
from cobot7_env.experiments.cosim_policy import run_cosim_policy
from cobot7_env.model.params import Model

#: The agents' mismatch, retyped here on purpose: the CLI test checks that --mismatch brings
#: cobot7_agents.config.MISMATCH, which must then equal this.
MISMATCH = {"payload_mass": 2.0, "joint_friction": 1.0}
QUIET = {"log": lambda *a: None}


@pytest.fixture(scope="module")
def residual_run(tmp_path_factory, c_compiler):
    """(run dir, its Cobot7Policy.fmu): a tiny residual PPO run on TrackLine (it needs to act,
    not to be good), as tests/agents/test_policy_fmu_loop.py trains it."""
    pytest.importorskip("stable_baselines3")
    from cobot7_agents.policy_fmu import build_policy_fmu
    from cobot7_agents.train import train

    from ..agents.test_policy_fmu_loop import RUNS

    algo, hp = RUNS["residual"]
    root = tmp_path_factory.mktemp("compare")
    run = train(algo, "cobot7/TrackLine-v0", control="residual", steps=128, seed=0, out=root / "run",
                progress_bar=False, hyperparams=hp, env_kwargs={"max_episode_steps": 50},
                checkpoint_freq=10**6, log=lambda *_: None)
    return run, build_policy_fmu(run, root / "Cobot7Policy.fmu")


@pytest.fixture(scope="module")
def fmus(c_compiler):
    """(controller FMU, dynamics FMU) of the model file, from the user's cache."""
    from cobot7_env.export.fmu import ensure_fmu

    return ensure_fmu(spec="controller"), ensure_fmu()


@pytest.fixture(scope="module")
def compared(residual_run, fmus, tmp_path_factory):
    """The comparison under the mismatch, and the folder it wrote."""
    out = tmp_path_factory.mktemp("cmp")
    rows = run_cosim_compare("line", residual_run[1], out, *fmus, mismatch=MISMATCH, run="tiny", **QUIET)
    return rows, out


@pytest.mark.slow  # three loops of the line (3 s at 1 kHz each) and a policy FMU's build
def test_the_table_equals_each_controller_run_alone(compared, residual_run, fmus, tmp_path):
    rows, out = compared
    run_cosim_fmus("line", tmp_path / "ctl", controller_fmu=fmus[0], fmu_path=fmus[1], mismatch=MISMATCH, **QUIET)
    run_cosim_policy("line", residual_run[1], tmp_path / "pol", fmu_path=fmus[1], mismatch=MISMATCH, **QUIET)
    ctl = json.loads((tmp_path / "ctl" / "summary.json").read_text())["line"]["dynamic"]
    pol = json.loads((tmp_path / "pol" / "summary.json").read_text())["line"]
    c, p = rows["controller"], rows["policy"]
    assert c["rms_position_error_m"] == ctl["rms_position_error_m"]
    assert c["max_position_error_m"] == ctl["max_position_error_m"]
    assert c["max_abs_torque_per_joint_nm"] == ctl["max_abs_torque_nm"]
    assert c["max_abs_torque_nm"] == max(ctl["max_abs_torque_nm"])
    for key in ("rms_position_error_m", "final_position_error_m", "max_position_error_m"):
        assert p[key] == pol[key], key
    assert p["ticks"] == c["ticks"] == pol["ticks"] == 3000
    # the files: the json is the rows, the table shows them, the figure is a PNG
    written = json.loads((out / "comparison.json").read_text())
    assert written["line"]["controller"] == c
    assert written["meta"]["mismatch"] == MISMATCH
    table = (out / "comparison.md").read_text()
    assert f"| {c['rms_position_error_m']:.3e} |" in table and f"| {p['final_position_error_m']:.3e} |" in table
    assert (out / "comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_the_mismatch_reaches_the_dynamics_fmu(compared, residual_run, fmus, tmp_path):
    """The nominal plant: the paper's controller tracks to its 1e-4 m; under the payload and the
    friction it does not (the README's expert row: 1.7e-2 m RMS on PyBullet)."""
    nominal = run_cosim_compare("line", residual_run[1], tmp_path, *fmus, figures=False, **QUIET)
    assert nominal["controller"]["max_position_error_m"] < 1e-4
    assert compared[0]["controller"]["rms_position_error_m"] > 100 * nominal["controller"]["rms_position_error_m"]
    assert not (tmp_path / "comparison.png").exists()


@pytest.mark.slow
def test_the_policy_row_equals_the_env_on_the_fmu_plant(compared, residual_run):
    """The env under SB3's predict on plant="fmu" with the same payload and friction: the position
    error at every step within 1e-6 m, the final one too."""
    from ..agents.test_policy_fmu_loop import env_episode

    env = env_episode(residual_run[0], "line", float64=False, ticks=3000, plant_kwargs=MISMATCH)
    loop = compared[0]["policy"]
    assert len(env["error"]) == 301  # 300 steps of 10 ticks and the start
    assert abs(env["error"][-1] - loop["final_position_error_m"]) < 1e-6
    assert abs(env["error"].max() - loop["max_position_error_m"]) < 1e-6


def test_arm_parameters_are_the_env_plants():
    """The FMU plant's set_payload and set_damping values: the payload at the offset (0 by
    default), the model's damping plus the friction per joint."""
    model = Model.default()
    p = arm_parameters({"payload_mass": 2.0, "joint_friction": [0.0, 1, 2, 3, 4, 5, 6]}, model)
    assert p["payload_mass"] == 2.0 and [p[f"payload_offset[{k}]"] for k in (1, 2, 3)] == [0.0, 0.0, 0.0]
    np.testing.assert_array_equal([p[f"damping[{i}]"] for i in range(1, 8)], np.asarray(model.damping) + np.arange(7))
    assert arm_parameters(None, model) == {} == arm_parameters({}, model)


@pytest.mark.parametrize("mismatch, message", [
    ({"torque_noise_std": 0.1}, (r"^mismatch: 'torque_noise_std' is no parameter of the dynamics FMU; expected keys "
                                 r"among \('payload_mass', 'payload_offset', 'joint_friction'\)$")),
    ({"payload_mass": -1.0}, r"^payload_mass: expected numbers >= 0 \(one number >= 0, kg\), got -1.0$"),
    ({"joint_friction": [1.0, 2.0]}, r"^joint_friction: expected one number >= 0 or 7"),
    ([("payload_mass", 1.0)], r"^mismatch: expected None or a dict"),
])
def test_a_bad_mismatch_is_refused_before_any_work(mismatch, message, tmp_path):
    with pytest.raises(Cobot7ValueError, match=message):
        run_cosim_compare("line", tmp_path / "none.fmu", tmp_path / "out", mismatch=mismatch, **QUIET)
    assert not (tmp_path / "out").exists()


def test_a_missing_policy_fmu_is_refused_before_any_work(tmp_path):
    from cobot7_env.errors import MissingPathError

    with pytest.raises(MissingPathError, match=r"policy_fmu .*none\.fmu: no such FMU file"):
        run_cosim_compare("line", tmp_path / "none.fmu", tmp_path / "out", **QUIET)
    assert not (tmp_path / "out").exists()


def test_the_table_says_the_plant_and_an_early_end():
    row = {"rms_position_error_m": 1e-3, "final_position_error_m": 2e-3, "max_position_error_m": 3e-3,
           "max_abs_torque_nm": 40.0, "ticks": 3000}
    text = markdown("line", {"controller": row, "policy": {**row, "stopped": "tick 7: ..."}},
                    {"mismatch": MISMATCH, "run": "r", "dt_s": 1e-3})
    assert "payload_mass = 2.0, joint_friction = 1.0" in text and "ended early: tick 7" in text
    assert text.count("| 1.000e-03 | 2.000e-03 | 3.000e-03 | 4.000e+01 |") == 2


@pytest.mark.parametrize("argv, message", [
    (["cosim", "--case", "line", "--compare"], "--compare: needs --fmus and --policy RUN"),
    (["cosim", "--case", "line", "--mismatch"], "--mismatch: needs --fmus"),
    (["cosim", "--case", "line", "--fmus", "--policy", "x", "--controller-fmu", "c.fmu"],
     "--policy: needs --fmus and no --controller-fmu"),
])
def test_the_cli_refuses_compare_and_mismatch_out_of_place(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"cobot7 cosim: error: {message}"), err


@pytest.mark.slow  # builds the run's policy FMU from the command line
def test_the_cli_compares_under_the_agents_mismatch(residual_run, fmus, tmp_path, capsys):
    from cobot7_agents.config import MISMATCH as AGENTS

    out = tmp_path / "cli"
    assert main(["cosim", "--fmus", "--policy", str(residual_run[0]), "--compare", "--mismatch", "--case", "line",
                 "--out", str(out), "--controller-fmu", str(fmus[0]), "--fmu", str(fmus[1])]) == 0
    meta = json.loads((out / "comparison.json").read_text())["meta"]
    assert meta["mismatch"] == AGENTS == MISMATCH and meta["run"] == str(residual_run[0])
    assert {p.name for p in out.iterdir()} == {"comparison.json", "comparison.md", "comparison.png"}
    assert f"out: {out}" in capsys.readouterr().out


def test_mismatch_without_the_rl_extra_is_one_line(tmp_path):
    """--mismatch reads the agents' config only when it runs: with the rl extra's modules hidden,
    one line naming the extra, exit 2, before any FMU is built."""
    from ..cli.test_app import _run_hidden

    proc = _run_hidden("sys.exit(main(['cosim', '--case', 'line', '--fmus', '--mismatch', '--out', 'o']))", tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == ("cobot7 cosim: error: needs the rl extra (yaml is not installed): "
                           "pip install 'cobot7-env[rl]'\n")
    assert not (tmp_path / "o").exists()
