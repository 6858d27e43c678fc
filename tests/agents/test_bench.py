"""cobot7_agents.bench: every column of the table, determinism under the seed, and which
directories count as runs."""
from __future__ import annotations

import csv
import json

import pytest

pytest.importorskip("stable_baselines3")

from cobot7_env.errors import Cobot7ValueError  # noqa: E402

from cobot7_agents import bench  # noqa: E402

from .common import LINE, REACH  # noqa: E402


def test_bench_writes_every_column_and_is_deterministic(trained, tmp_path):
    root, _ = trained
    kwargs = dict(runs_dir=root, episodes=1, seed=5, max_episode_steps=20, log=lambda *_: None)
    rows = bench.run_bench(out=tmp_path / "a", **kwargs)
    # per plant: expert + sac + td3 on Reach, expert + ppo on TrackLine residual
    assert len(rows) == 2 * (3 + 2)
    with open(tmp_path / "a" / "bench.csv") as fh:
        table = list(csv.DictReader(fh))
    assert tuple(table[0].keys()) == bench.COLUMNS and len(table) == len(rows)
    for row in table:
        assert all(row[k] != "" for k in bench.COLUMNS)
    assert {r["plant"] for r in table} == {"nominal", "mismatch"}
    assert {r["policy"] for r in table} == {"expert", "sac_tiny", "td3_tiny", "ppo_tiny"}
    md = (tmp_path / "a" / "bench.md").read_text()
    assert md.count("\n| ") == len(rows) + 1 and "torque RMS" in md and "train steps" in md
    short = (tmp_path / "a" / "bench_short.md").read_text().splitlines()[-len(rows) - 2:]
    assert short[0].count("|") == len(bench.SHORT_COLUMNS) + 1 and "final pos err (m)" in short[0]
    assert [line.split(" | ")[0] for line in short[2:]] == ["| " + r["policy"] for r in rows]
    data = json.loads((tmp_path / "a" / "bench.json").read_text())
    assert all(len(r["series"]["time_s"]) == 20 for r in data["rows"])
    for name in ("learning_curves.png", "error_vs_time_Reach-v0_task_nominal.png",
                 "error_vs_time_TrackLine-v0_residual_mismatch.png", "bench_meta.json"):
        assert (tmp_path / "a" / name).is_file(), name
    bench.run_bench(out=tmp_path / "b", **kwargs)
    for name in ("bench.csv", "bench.md", "bench_short.md", "bench.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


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


def test_find_runs_takes_finished_runs_only(trained, tmp_path):
    root, dirs = trained
    assert [r["name"] for r in bench.find_runs(root)] == sorted(d.name for d in dirs.values())
    for name, cfg, meta in (("done", "algo: sac\nenv_id: cobot7/Reach-v0\n", {"finished": True}),
                            ("running", "algo: sac\nenv_id: cobot7/Reach-v0\n", {"finished": False}),
                            ("foreign", "gamma: 0.9\n", {})):
        (tmp_path / name).mkdir()
        (tmp_path / name / "config.yaml").write_text(cfg)
        (tmp_path / name / "model.zip").write_bytes(b"")
        (tmp_path / name / "meta.json").write_text(json.dumps(meta))
    (tmp_path / "done" / "checkpoints").mkdir()  # a checkpoint folder is never a run
    (tmp_path / "done" / "checkpoints" / "config.yaml").write_text("algo: sac\nenv_id: cobot7/Reach-v0\n")
    (tmp_path / "done" / "checkpoints" / "model.zip").write_bytes(b"")
    assert [r["name"] for r in bench.find_runs(tmp_path)] == ["done"]


def test_bench_bad_input_is_a_user_error(tmp_path):
    with pytest.raises(FileNotFoundError) as missing:
        bench.run_bench(runs_dir=tmp_path / "none", out=tmp_path / "out")
    assert missing.value.filename == str(tmp_path / "none")
    with pytest.raises(Cobot7ValueError, match="--plants: expected some of nominal, mismatch, got 'moon'"):
        bench.run_bench(runs_dir=tmp_path, out=tmp_path / "out", plants=("moon",))
    with pytest.raises(Cobot7ValueError, match="--env: expected a cobot7 env ID"):
        bench.run_bench(runs_dir=tmp_path, out=tmp_path / "out", expert_envs=["cobot7/Nope-v0:task"])
    assert list(tmp_path.iterdir()) == []
