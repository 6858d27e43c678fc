"""cobot7_agents.sweep_speed: steps and wall seconds to 95 % success, on synthetic sweep cells whose
checkpoint success rates are set here (each seed reaches 1.0 at a step of its own)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from cobot7_agents import stats, sweep_report, sweep_speed, sweep_stats

from .common import FAST, REACH, _eps

#: per seed: the checkpoint step from which every episode succeeds (None: never), training seconds per step
SEEDS = {0: (1000, 2e-3), 1: (1000, 3e-3), 2: (2000, 4e-3), 3: (3000, 2.5e-3), 4: (None, 5e-3)}
STEPS = (1000, 2000, 3000, 4000)


def _cell(root, seed, solved_at, per_step):
    def eps(ok):
        return [dict(e, success=ok) for e in _eps(1e-3)]

    cfg = {"algo": "td3", "env": REACH, "control": "task", "mismatch": False, "seed": seed, "steps": STEPS[-1],
           "checkpoint_freq": 1000}
    res = {"config": cfg, "final": {"episodes": eps(solved_at is not None)},
           "checkpoints": [{"steps": s, "episodes": eps(solved_at is not None and s >= solved_at)} for s in STEPS],
           "train": {"steps": STEPS[-1]}, "time": {"train_s": per_step * STEPS[-1]}}
    (root / f"cells/td3_{seed}").mkdir(parents=True)
    (root / f"cells/td3_{seed}/result.json").write_text(json.dumps(res))


@pytest.fixture
def sweep(tmp_path):
    for seed, (at, per_step) in SEEDS.items():
        _cell(tmp_path, seed, at, per_step)
    return tmp_path


def test_steps_and_seconds_to_95_percent_are_read_off_the_curve(sweep):
    doc = sweep_report.write_sweep_stats(sweep, **FAST)
    (row,) = doc["rows"]
    t = row["to_success"]
    assert t["per_seed_steps"] == [SEEDS[s][0] for s in range(5)]
    # the IQM over 5 seeds of the success rate: the middle 3 after dropping one at each end (int(0.25 * 5) = 1)
    by_hand = [np.sort([float(at is not None and s >= at) for at, _ in SEEDS.values()])[1:4].mean() for s in STEPS]
    assert row["curve"]["success_rate"]["iqm"] == pytest.approx(by_hand)
    assert t["steps_iqm"] == next(s for s, v in zip(STEPS, by_hand) if v >= 0.95) == 3000
    low = row["curve"]["success_rate"]["low"]
    assert t["steps_low"] == next((s for s, v in zip(STEPS, low) if v >= 0.95), None)
    per_step = stats.iqm(np.array([p for _, p in SEEDS.values()]))
    assert t["seconds_per_step"] == pytest.approx(per_step) and t["wall_s_iqm"] == pytest.approx(3000 * per_step)
    md = (sweep / "stats.md").read_text()
    assert "Steps to 95 % success" in md and "| 1000, 1000, 2000, 3000, never |" in md


def test_a_row_without_checkpoints_or_timings_has_none_and_never_is_none(tmp_path):
    assert sweep_speed.time_to_success({"steps": []}, []) is None
    cell = {"checkpoints": {1000: {0: {"success": 0.0}}}}  # no timing: no seconds
    curve = {"steps": [1000], "success_rate": {"iqm": [0.0], "low": [0.0]}}
    t = sweep_speed.time_to_success(curve, [cell])
    assert t["steps_iqm"] is None and t["wall_s_iqm"] is None and t["seconds_per_step"] is None
    assert t["per_seed_steps"] == [None]
    assert sweep_stats._seconds_per_step({"time": {"train_s": 2.0}, "train": {"steps": 0}}) is None
    assert sweep_stats._seconds_per_step({"time": {"train_s": 2.0}, "train": {"steps": 4}}) == 0.5
