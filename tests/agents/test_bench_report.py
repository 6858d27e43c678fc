"""cobot7_agents.bench_report: the bench's tables, bench.json and plots, from the rows of a real
bench (the trained runs) and from rows written here."""
from __future__ import annotations

import csv
import json

import pytest

pytest.importorskip("stable_baselines3")

from cobot7_agents import bench, bench_report  # noqa: E402


@pytest.mark.slow  # the trained runs
def test_bench_writes_every_column_and_is_deterministic(trained, tmp_path):
    root, _ = trained
    kwargs = dict(runs_dir=root, episodes=1, seed=5, max_episode_steps=20, log=lambda *_: None)
    rows = bench.run_bench(out=tmp_path / "a", **kwargs)
    # per plant: expert + crossq + sac + td3 + tqc on Reach, expert + ppo on TrackLine residual
    assert len(rows) == 2 * (5 + 2)
    with open(tmp_path / "a" / "bench.csv") as fh:
        table = list(csv.DictReader(fh))
    assert tuple(table[0].keys()) == bench_report.COLUMNS and len(table) == len(rows)
    for row in table:
        assert all(row[k] != "" for k in bench_report.COLUMNS)
    assert {r["plant"] for r in table} == {"nominal", "mismatch"}
    assert {r["policy"] for r in table} == {"expert", "crossq_tiny", "sac_tiny", "td3_tiny", "tqc_tiny", "ppo_tiny"}
    md = (tmp_path / "a" / "bench.md").read_text()
    assert md.count("\n| ") == len(rows) + 1 and "torque RMS" in md and "train steps" in md
    short = (tmp_path / "a" / "bench_short.md").read_text().splitlines()[-len(rows) - 2:]
    assert short[0].count("|") == len(bench_report.SHORT_COLUMNS) + 1 and "final pos err (m)" in short[0]
    assert [line.split(" | ")[0] for line in short[2:]] == ["| " + r["policy"] for r in rows]
    data = json.loads((tmp_path / "a" / "bench.json").read_text())
    assert all(len(r["series"]["time_s"]) == 20 for r in data["rows"])
    for name in ("learning_curves.png", "error_vs_time_Reach-v0_task_nominal.png",
                 "error_vs_time_TrackLine-v0_residual_mismatch.png", "bench_meta.json"):
        assert (tmp_path / "a" / name).is_file(), name
    bench.run_bench(out=tmp_path / "b", **kwargs)
    for name in ("bench.csv", "bench.md", "bench_short.md", "bench.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def _row(policy, plant, err, **iface):
    return {"policy": policy, "env": "cobot7/Reach-v0", "control": "task", "plant": plant, "success_rate": 0.5,
            "pos_err_mean_m": err, "pos_err_rms_m": 2 * err, "pos_err_max_m": 4 * err, "pos_err_final_m": err / 2,
            "ori_err_mean_rad": 0.01, "min_joint_margin": 0.25, "torque_rms": 0.125, "return_mean": -3.5,
            "episodes": 2, "terminated": 1, "train_steps": 0 if policy == "expert" else 1000, "train_wall_s": 12.3,
            "interface": {"control": "task", **iface}, "run": None,
            "series": {"time_s": [0.1, 0.2], "position_error_m": [err, 0.0]}}


def test_write_outputs_formats_each_column_and_names_each_plot(tmp_path):
    rows = [_row("expert", "nominal", 1e-3), _row("sac_tiny", "nominal", 2e-3), _row("expert", "mismatch", 3e-3),
            _row("expert", "nominal", 5e-3, action_rate_hz=50)]  # another interface, same plot stem
    skipped = [{"path": "runs/bad", "reason": "bad config.yaml: x"}]
    bench_report.write_outputs(rows, [], tmp_path, 2, 7, skipped, plants={"nominal": {}, "mismatch": {"payload_kg": 1}},
                               track_success_m=0.02)
    with open(tmp_path / "bench.csv") as fh:
        table = list(csv.DictReader(fh))
    assert tuple(table[1]) == bench_report.COLUMNS and table[1]["pos_err_rms_m"] == "0.004"  # csv: full precision
    md = (tmp_path / "bench.md").read_text()
    assert md.startswith("2 episodes per row, reset seeds 7..8; plants: nominal = as modelled; mismatch = "
                         "{'payload_kg': 1}. Track success: no termination and position error < 0.02 m throughout.\n\n")
    assert ("| sac_tiny | Reach-v0 | task | nominal | 0.50 | 2.00e-03 | 4.00e-03 | 8.00e-03 | 1.00e-03 | 1.00e-02 "
            "| 0.250 | 0.125 | -3.5 | 2 | 1 | 1000 | 12 |\n") in md
    assert md.endswith("|\n\nSkipped runs:\n\n- `runs/bad`: bad config.yaml: x\n")
    short = (tmp_path / "bench_short.md").read_text()
    assert ("| policy | env | control | plant | success | pos err RMS (m) | final pos err (m) | ori err mean (rad) "
            "| torque RMS (/tau_max) | train steps | train wall (s) |\n") in short
    sac = "| sac_tiny | Reach-v0 | task | nominal | 0.50 | 4.00e-03 | 1.00e-03 | 1.00e-02 | 0.125 | 1000 | 12 |\n"
    assert sac in short
    data = json.loads((tmp_path / "bench.json").read_text())
    assert data["track_success_m"] == 0.02 and data["plants"]["mismatch"] == {"payload_kg": 1}
    assert data["skipped"] == skipped and data["episodes"] == 2 and data["seed"] == 7
    assert data["rows"] == rows and "engines" not in data
    # one plot per (env, control, interface, plant); no finished run: no learning curves
    assert sorted(p.name for p in tmp_path.glob("*.png")) == [
        "error_vs_time_Reach-v0_task_mismatch.png", "error_vs_time_Reach-v0_task_nominal.png",
        "error_vs_time_Reach-v0_task_nominal_2.png"]
    assert (tmp_path / "error_vs_time_Reach-v0_task_nominal_2.png").read_bytes()[:4] == b"\x89PNG"
