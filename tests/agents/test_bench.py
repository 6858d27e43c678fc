"""cobot7_agents.bench: determinism under the seed, which directories count as runs, bad input, and
the rows of each engine (sim-to-sim); the tables' columns: test_bench_report."""
from __future__ import annotations

import csv
import json

import pytest

pytest.importorskip("stable_baselines3")

from cobot7_env.errors import Cobot7ValueError  # noqa: E402

from cobot7_agents import bench, bench_report  # noqa: E402

from .common import LINE, REACH  # noqa: E402


@pytest.mark.parametrize("env_id", (REACH, LINE))
def test_bench_evaluate_expert_deterministic_under_seed(env_id):
    # motor-torque noise and random goals (Reach) make the seed matter (the task-mode expert reads
    # the commanded pose, not the observation, so observation noise would not)
    kwargs = {"control": "task", "torque_noise_std": 0.005}
    first = bench.evaluate(env_id, kwargs, bench.expert_predict, 2, 3, max_episode_steps=30)
    again = bench.evaluate(env_id, kwargs, bench.expert_predict, 2, 3, max_episode_steps=30)
    other = bench.evaluate(env_id, kwargs, bench.expert_predict, 2, 4, max_episode_steps=30)
    assert first == again
    assert first["pos_err_mean_m"] != other["pos_err_mean_m"]


def _copy_run(src, dst, **meta):
    import shutil

    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("checkpoints", "monitor", "*.png"))
    if meta:
        (dst / "meta.json").write_text(json.dumps({**json.loads((dst / "meta.json").read_text()), **meta}))
    return dst


def _odd_runs(trained, tmp_path):
    """tmp_path/runs with one good run and one of each kind the bench skips."""
    _, dirs = trained
    root = tmp_path / "runs"
    _copy_run(dirs["sac"], root / "done")
    _copy_run(dirs["sac"], root / "running", finished=False)
    truncated = _copy_run(dirs["sac"], root / "truncated")
    data = (truncated / "model.zip").read_bytes()
    (truncated / "model.zip").write_bytes(data[: len(data) // 2])
    _copy_run(dirs["sac"], root / "badyaml")
    (root / "badyaml" / "config.yaml").write_text("algo: [sac\n")
    (root / "foreign").mkdir()
    (root / "foreign" / "config.yaml").write_text("gamma: 0.9\n")
    (root / "killed").mkdir()
    (root / "killed" / "config.yaml").write_text(f"algo: sac\nenv_id: {REACH}\n")
    (root / "done" / "checkpoints").mkdir()  # a checkpoint folder is never a run
    (root / "done" / "checkpoints" / "config.yaml").write_text(f"algo: sac\nenv_id: {REACH}\n")
    return root


@pytest.mark.slow  # the trained runs
def test_scan_runs_benches_finished_loadable_runs_and_names_the_rest(trained, tmp_path):
    root, dirs = trained
    assert [r["name"] for r in bench.find_runs(root)] == sorted(d.name for d in dirs.values())
    runs_dir = _odd_runs(trained, tmp_path)
    found, skipped = bench.scan_runs(runs_dir)
    assert [r["name"] for r in found] == ["done"]
    reasons = {s["path"]: s["reason"] for s in skipped}
    assert sorted(reasons) == [str(runs_dir / n) for n in ("badyaml", "foreign", "killed", "running", "truncated")]
    assert reasons[str(runs_dir / "badyaml")].startswith("bad config.yaml: ")
    assert reasons[str(runs_dir / "foreign")].startswith("bad config.yaml: ")
    assert reasons[str(runs_dir / "killed")].startswith("unfinished: no model.zip")
    assert reasons[str(runs_dir / "running")].startswith("unfinished: meta.json says finished: false")
    assert reasons[str(runs_dir / "truncated")].startswith("cannot load its model: ")


@pytest.mark.slow  # the trained runs
def test_bench_never_destroys_a_table(trained, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "bench.md").write_text("| a filled table |\n")
    kwargs = dict(out=out, episodes=1, seed=5, max_episode_steps=5, plants=("nominal",), log=lambda *_: None)
    with pytest.raises(FileNotFoundError, match="--runs .*: no such directory"):
        bench.run_bench(runs_dir=tmp_path / "mistyped", **kwargs)
    (tmp_path / "empty").mkdir()
    with pytest.raises(Cobot7ValueError, match="no run directory in it"):
        bench.run_bench(runs_dir=tmp_path / "empty", **kwargs)
    runs_dir = _odd_runs(trained, tmp_path)
    (tmp_path / "bad").mkdir()
    import shutil

    shutil.copytree(runs_dir / "truncated", tmp_path / "bad" / "truncated")
    with pytest.raises(Cobot7ValueError, match=r"no run could be benched \(1 skipped: .*truncated: cannot load"):
        bench.run_bench(runs_dir=tmp_path / "bad", **kwargs)
    assert (out / "bench.md").read_text() == "| a filled table |\n"
    assert sorted(p.name for p in out.iterdir()) == ["bench.md"]
    # one good run among bad ones: its rows are written, the others listed as skipped
    log = []
    rows = bench.run_bench(runs_dir=runs_dir, **{**kwargs, "log": log.append})
    assert [r["policy"] for r in rows] == ["expert", "done"]
    md = (out / "bench.md").read_text()
    assert "| done |" in md and "Skipped runs:" in md and f"`{runs_dir / 'truncated'}`: cannot load" in md
    assert len(json.loads((out / "bench.json").read_text())["skipped"]) == 5
    assert sum(line.startswith("skipped ") for line in log) == 5


def test_bench_bad_input_is_a_user_error(tmp_path):
    with pytest.raises(FileNotFoundError) as missing:
        bench.run_bench(runs_dir=tmp_path / "none", out=tmp_path / "out")
    assert missing.value.filename == str(tmp_path / "none")
    with pytest.raises(Cobot7ValueError, match="--plants: expected some of nominal, mismatch, got 'moon'"):
        bench.run_bench(runs_dir=tmp_path, out=tmp_path / "out", plants=("moon",))
    with pytest.raises(Cobot7ValueError, match="--env: expected a cobot7 env ID"):
        bench.run_bench(runs_dir=tmp_path, out=tmp_path / "out", expert_envs=["cobot7/Nope-v0:task"])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow  # the trained runs
def test_bench_on_two_engines_names_each_and_keeps_pybullet_rows(trained, tmp_path):
    pytest.importorskip("mujoco")  # the mujoco extra (in dev)
    from cobot7_agents import engines

    root, _ = trained
    kwargs = dict(runs_dir=root, episodes=1, seed=5, max_episode_steps=20, plants=("nominal",), log=lambda *_: None)
    rows = bench.run_bench(out=tmp_path / "e", engines=("pybullet", "mujoco"), **kwargs)
    # each policy's engines side by side: expert, crossq, sac, td3, tqc on Reach, expert, ppo on TrackLine
    assert [(r["policy"], r["engine"]) for r in rows] == [
        (p, e) for p in ("expert", "crossq_tiny", "sac_tiny", "td3_tiny", "tqc_tiny", "expert", "ppo_tiny")
        for e in ("pybullet", "mujoco")]
    assert {r["train_engine"] for r in rows if r["policy"] != "expert"} == {"pybullet"}
    assert {r["train_engine"] for r in rows if r["policy"] == "expert"} == {engines.NOT_TRAINED}
    with open(tmp_path / "e" / "bench.csv") as fh:
        table = list(csv.DictReader(fh))
    assert tuple(table[0]) == engines.with_columns(bench_report.COLUMNS, True) and table[0]["plant"] == "nominal"
    assert [(r["policy"], r["engine"]) for r in table] == [(r["policy"], r["engine"]) for r in rows]
    for name in ("bench.md", "bench_short.md"):
        md = (tmp_path / "e" / name).read_text()
        assert "| evaluated on | trained on |" in md and md.count("| mujoco | pybullet |") == 5, name  # the 5 policies
        assert "mujoco = MuJoCo" in md
    data = json.loads((tmp_path / "e" / "bench.json").read_text())
    assert list(data["engines"]) == ["mujoco", "pybullet"] and all("engine" in r for r in data["rows"])
    assert json.loads((tmp_path / "e" / "bench_meta.json").read_text())["engines"].keys() == {"pybullet", "mujoco"}
    for name in ("error_vs_time_TrackLine-v0_residual_nominal_mujoco.png",
                 "error_vs_time_Reach-v0_task_nominal_pybullet.png"):
        assert (tmp_path / "e" / name).is_file(), name
    # the PyBullet rows are the default bench's, which writes no engine column
    default = bench.run_bench(out=tmp_path / "d", **kwargs)
    strip = [{k: v for k, v in r.items() if k not in engines.COLUMNS} for r in rows if r["engine"] == "pybullet"]
    assert strip == default and not any("engine" in r for r in default)
    assert "evaluated on" not in (tmp_path / "d" / "bench.md").read_text()


@pytest.mark.slow  # the trained runs
def test_a_mismatched_or_garbled_run_is_skipped_with_one_line_and_the_others_benched(trained, tmp_path):
    """A config.yaml that says torque over a task-mode model.zip, or a truncated meta.json: skipped,
    named in one line each, and the table of the others is written."""
    _, dirs = trained
    root = tmp_path / "runs"
    _copy_run(dirs["sac"], root / "good")
    torque = _copy_run(dirs["sac"], root / "torque")
    (torque / "config.yaml").write_text((torque / "config.yaml").read_text().replace("control: task", "control: torque"))
    garbled = _copy_run(dirs["td3"], root / "garbled")
    (garbled / "meta.json").write_text((garbled / "meta.json").read_text()[:40])
    log = []
    rows = bench.run_bench(runs_dir=root, out=tmp_path / "out", episodes=1, seed=5, max_episode_steps=5,
                           plants=("nominal",), log=log.append)
    assert [r["policy"] for r in rows] == ["expert", "good"]
    skipped = [line for line in log if line.startswith("skipped ")]
    assert skipped == [
        f"skipped {garbled}: bad meta.json: {garbled / 'meta.json'}: expected a run's meta.json (a JSON object), got "
        + skipped[0].split(", got ", 1)[1],
        f"skipped {torque}: its model.zip does not fit its config.yaml ({REACH}, control torque): action_space "
        + skipped[1].split(": action_space ", 1)[1]]
    assert "truncated or garbled" in skipped[0] and "Box(7,) in the env" in skipped[1]
    assert "| good |" in (tmp_path / "out" / "bench.md").read_text()
