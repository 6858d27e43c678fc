"""cobot7_agents.cell, in this process: a cell's result.json (per-episode scores of the final model
and of each checkpoint), evaluating checkpoints inside training does not change the run, and a
finished cell is not trained again."""
from __future__ import annotations

import json

import pytest

pytestmark = pytest.mark.slow  # trains a cell
pytest.importorskip("stable_baselines3")

from cobot7_agents import cell as cellmod  # noqa: E402
from cobot7_agents import grid as gridmod  # noqa: E402
from cobot7_agents import runs  # noqa: E402

from .common import REACH  # noqa: E402

GRID = (f"algo: td3\nenv: {REACH}\ncontrol: task\nseed: 3\nsteps: 300\ncheckpoint_freq: 100\n"
        "hyperparams: {learning_starts: 100, buffer_size: 1000, batch_size: 32, policy_kwargs.net_arch: [16]}\n"
        "env_kwargs: {max_episode_steps: 50}\n")


class _Quiet:
    def __init__(self):
        self.sent = []

    def send(self, kind, data=None):
        self.sent.append((kind, data))

    def parent_gone(self):
        return False


def _spec(tmp_path, name: str, evaluation: str):
    path = tmp_path / f"{name}.yaml"
    path.write_text(GRID + evaluation)
    (cell,) = gridmod.cells(gridmod.load_grid(path))
    return cellmod.prepare(cell, tmp_path / name / cell.name, ["cobot7", "sweep", str(path)])


def _run(spec):
    report = _Quiet()
    result = cellmod.train_and_evaluate(spec, report, lambda *_: None)
    return result, report


def test_result_and_checkpoint_evaluations_leave_the_run_unchanged(tmp_path):
    import torch

    from cobot7_agents.loading import load_model

    spec = _spec(tmp_path, "a", "eval: {episodes: 2, seed: 7, max_episode_steps: 20}\n")
    result, report = _run(spec)
    cell_dir = tmp_path / "a" / json.loads(json.dumps(result))["name"]
    assert json.loads((cell_dir / cellmod.RESULT).read_text()) == result
    assert cellmod.read_result(cell_dir, spec["hash"]) == result and cellmod.read_result(cell_dir, "x") is None
    assert result["hash"] == spec["hash"] and result["final"]["steps"] == 300
    assert {k: result["config"][k] for k in ("algo", "env_id", "seed", "mismatch", "n_timesteps")} == {
        "algo": "td3", "env_id": REACH, "seed": 3, "mismatch": False, "n_timesteps": 300}
    assert result["config"]["env_kwargs"]["control"] == "task" and "command" not in result["config"]
    assert [e["seed"] for e in result["final"]["episodes"]] == [7, 8]
    assert set(result["final"]["episodes"][0]) == {"seed", "success", "return", "pos_err_rms_m", "pos_err_final_m",
                                                  "pos_err_max_m", "terminated"}
    assert result["final"]["mean"]["return"] == pytest.approx(sum(e["return"] for e in result["final"]["episodes"]) / 2)
    assert [c["steps"] for c in result["checkpoints"]] == [100, 200]  # pruned to two on disk, all evaluated
    assert runs.checkpoint_steps(cell_dir) == [200, 300]
    assert result["evaluation"]["env_kwargs"] == {"control": "task", "max_angular_speed": 0.1}  # no reward kwargs
    assert 0 < result["time"]["train_s"] <= result["train"]["wall_time_s"] and result["time"]["eval_s"] > 0
    assert runs.read_yaml(cell_dir / runs.CONFIG)["command"] == f"cobot7 sweep {tmp_path / 'a.yaml'}"
    assert ("progress", {"steps": 300, "target": 300, "rate": 0.0, "phase": "evaluating"}) in report.sent
    # the same cell without checkpoint evaluations (another hash) trains bit for bit the same run
    other = _spec(tmp_path, "b", "eval: {episodes: 2, seed: 7, max_episode_steps: 20, checkpoints: false}\n")
    assert other["hash"] != spec["hash"]
    plain, _ = _run(other)
    assert plain["checkpoints"] == [] and plain["final"]["episodes"] == result["final"]["episodes"]
    a = load_model(cell_dir / runs.MODEL, "td3", inference=True).policy.state_dict()
    b = load_model(tmp_path / "b" / plain["name"] / runs.MODEL, "td3", inference=True).policy.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    # done: nothing is trained or evaluated again
    segments = runs.read_meta(cell_dir)["segments"]
    again, report = _run(spec)
    assert again == result and report.sent == [] and runs.read_meta(cell_dir)["segments"] == segments


def test_the_final_model_is_evaluated_on_every_engine_and_plant_of_the_grid(tmp_path):
    # The cell's own plant (pybullet, nominal) among them gives the final evaluation's episodes to the
    # bit: the same model on the same seeded episodes. The mismatch moves the arm (another error).
    spec = _spec(tmp_path, "e", "eval: {episodes: 2, seed: 7, max_episode_steps: 20, checkpoints: false, "
                                "engines: [pybullet, ideal], plants: [nominal, mismatch]}\n")
    result, report = _run(spec)
    pairs = [(r["engine"], r["plant"]) for r in result["engines"]]
    assert pairs == [("pybullet", "nominal"), ("pybullet", "mismatch"), ("ideal", "nominal"), ("ideal", "mismatch")]
    by = {(r["engine"], r["plant"]): r for r in result["engines"]}
    assert by["pybullet", "nominal"]["episodes"] == result["final"]["episodes"]
    assert by["ideal", "mismatch"]["episodes"] != by["ideal", "nominal"]["episodes"]
    assert all([e["seed"] for e in r["episodes"]] == [7, 8] for r in result["engines"])
    assert ("progress", {"phase": "evaluating on every engine"}) in report.sent
    assert cellmod.engine_env_kwargs(result["config"], "fmu", "mismatch") == {
        "control": "task", "max_angular_speed": 0.1, "plant": "fmu", "payload_mass": 2.0, "joint_friction": 1.0}


def test_a_camera_cell_is_evaluated_on_the_observation_it_was_trained_on(tmp_path):
    # obs_mode, cameras and image_size are the policy's interface: its network takes their keys
    path = tmp_path / "pixels.yaml"
    path.write_text(GRID.replace("steps: 300\n", "steps: 120\n").replace("max_episode_steps: 50}", "max_episode_steps: 50, obs_mode: rgb, image_size: 36, "
                                 "cameras: [scene]}").replace(
        "policy_kwargs.net_arch: [16]}", "policy_kwargs.net_arch: [16], policy_kwargs.features_extractor_class: "
        "PixelGoalExtractor, policy_kwargs.features_extractor_kwargs: {cnn_output_dim: 8}}")
        + "eval: {episodes: 2, seed: 7, max_episode_steps: 20, checkpoints: false}\n")
    (cell,) = gridmod.cells(gridmod.load_grid(path))
    result, _ = _run(cellmod.prepare(cell, tmp_path / "p" / cell.name, ["cobot7", "sweep", str(path)]))
    assert [e["seed"] for e in result["final"]["episodes"]] == [7, 8]
    kwargs = cellmod.eval_env_kwargs(result["config"])
    assert (kwargs["obs_mode"], kwargs["image_size"], list(kwargs["cameras"])) == ("rgb", 36, ["scene"])
