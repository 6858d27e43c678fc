"""cobot7_agents.sweep_report: the files of a sweep's statistics (stats.md, the plots of each group)
on synthetic sweep directories (tests/agents/common.py; no training)."""
from __future__ import annotations

import json

from cobot7_agents import sweep_report

from .common import FAST, REACH, _cell, _eps, _expert


def test_groups_experts_and_skipped_cells(tmp_path):
    root = tmp_path / "sweep"
    for seed in (0, 1):
        _cell(root, f"n{seed}", "sac", seed, 1e-3)
        _cell(root, f"m{seed}", "sac", seed, 5e-3, mismatch=True, checkpoints=())
    _expert(root, (REACH, True, 1e-3))  # the mismatch plant's expert only
    (root / "broken").mkdir()
    (root / "broken" / "result.json").write_text("{")
    _cell(root, "unfinished", "sac", 7, 1e-3)
    res = json.loads((root / "unfinished" / "result.json").read_text())
    del res["final"]
    (root / "unfinished" / "result.json").write_text(json.dumps(res))
    _cell(root, "nan", "sac", 8, float("nan"))
    doc = sweep_report.write_sweep_stats(root, **FAST)
    assert [s["path"] for s in doc["skipped"]] == ["broken", "nan", "unfinished"]
    assert "JSONDecodeError" in doc["skipped"][0]["reason"] and "finite" in doc["skipped"][1]["reason"]
    assert doc["skipped"][2]["reason"] == "final: no episodes"
    mism, nominal = sorted(doc["rows"], key=lambda r: not r["key"]["mismatch"])
    assert mism["expert"] == {"env": REACH, "control": "task", "mismatch": True}
    assert mism["metrics"]["pos_err_rms_m"]["poi"] == 0.0 and mism["curve"]["steps"] == []
    assert nominal["expert"] is None and nominal["metrics"]["pos_err_rms_m"]["poi"] is None
    assert sorted(doc["plots"]) == ["performance_profile_Reach-v0_task_mismatch.png",
                                    "performance_profile_Reach-v0_task_nominal.png",
                                    "sample_efficiency_Reach-v0_task_mismatch.png",
                                    "sample_efficiency_Reach-v0_task_nominal.png"]
    md = (root / "stats.md").read_text()
    assert "Skipped cells:\n\n- `broken`: JSONDecodeError" in md
    assert "| Reach-v0 | task | nominal | sac | 2 | 1.00 [1.00, 1.00] | - |" in md
    # an expert may name more config (env_kwargs): it then applies to those rows alone
    (root / "expert.json").write_text(json.dumps({"experts": [
        {"config": {"env": REACH, "mismatch": False, "env_kwargs": {"plant": "mujoco"}}, "episodes": _eps(1.0)}]}))
    assert all(r["expert"] is None for r in sweep_report.write_sweep_stats(root, **FAST)["rows"])
