"""cobot7_agents.sweep_engines on synthetic sweep directories (result.json cells with per-engine
evaluations written here; the expert's episodes made up by a stand-in evaluator: no training, no env)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from cobot7_agents import sweep_engines, sweep_report, sweep_stats
from cobot7_agents.config import MISMATCH

from .common import FAST, LINE, _eps

ENGINES = ("pybullet", "ideal")
#: the made-up RMS error of a run per (engine, plant), times (1 + seed): ideal transfers worse
ERR = {("pybullet", "nominal"): 1e-4, ("pybullet", "mismatch"): 2e-4, ("ideal", "nominal"): 1e-3,
       ("ideal", "mismatch"): 2e-3}
EXPERT_ERR = {"nominal": 5e-4, "mismatch": 1e-2}


def _cell(root, name, seed, engines):
    cfg = {"algo": "sac", "env": LINE, "control": "residual", "mismatch": True, "randomize": True, "seed": seed,
           "engines": list(engines), "steps": 200, "env_kwargs": {"control": "residual", "payload_mass": 2.0,
                                                                  "joint_friction": 1.0, "plant": engines[0]}}
    res = {"config": cfg, "final": {"episodes": _eps(ERR[ENGINES[0], "mismatch"] * (1 + seed))},
           "evaluation": {"env_id": LINE, "env_kwargs": {"control": "residual", "payload_mass": 2.0,
                                                          "joint_friction": 1.0, "plant": engines[0]},
                          "episodes": 4, "seed": 0, "max_episode_steps": None},
           "engines": [{"engine": e, "plant": p, "episodes": _eps(ERR[e, p] * (1 + seed))}
                       for e in ENGINES for p in ("nominal", "mismatch")]}
    (root / name).mkdir(parents=True)
    (root / name / "result.json").write_text(json.dumps(res))


@pytest.fixture
def sweep(tmp_path):
    root = tmp_path / "sweep"
    for seed in range(3):
        _cell(root, f"cells/one_{seed}", seed, ("pybullet",))
        _cell(root, f"cells/all_{seed}", seed, ("pybullet", "mujoco", "ideal", "fmu"))
    return root


def _settings(sweep_dir, cell):
    return json.loads((sweep_dir / cell["path"] / "result.json").read_text())["evaluation"]


def test_every_engine_and_plant_is_a_row_against_the_expert_there(sweep):
    seen = []

    def expert(settings):  # the expert's own episodes on that engine and plant
        seen.append(settings)
        plant = "mismatch" if "payload_mass" in settings["env_kwargs"] else "nominal"
        return _eps(EXPERT_ERR[plant])

    cells, _ = sweep_stats.load_cells(sweep)
    doc = sweep_engines.write_engine_stats(sweep, sweep, cells, _settings, expert, lambda *_: None, **FAST)
    # one expert per engine and plant, with the cells' settings on that engine and plant
    assert sorted((s["env_kwargs"]["plant"], "payload_mass" in s["env_kwargs"]) for s in seen) == [
        ("ideal", False), ("ideal", True), ("pybullet", False), ("pybullet", True)]
    assert all({k: s["env_kwargs"][k] for k in MISMATCH} == MISMATCH for s in seen if "payload_mass" in s["env_kwargs"])
    assert all(s["env_kwargs"]["control"] == "residual" and s["episodes"] == 4 for s in seen)
    # the rows: trained on one engine or four, times the engines and plants evaluated
    assert doc["row_keys"] == ["env", "control", "mismatch", "engines", "algo", "eval_plant", "eval_engine"]
    rows = {(tuple(r["key"]["engines"]), r["key"]["eval_engine"], r["key"]["eval_plant"]): r for r in doc["rows"]}
    assert len(rows) == 2 * 2 * 2
    for (_, engine, plant), r in rows.items():
        rms = r["metrics"]["pos_err_rms_m"]
        by_hand = [np.mean([e["pos_err_rms_m"] for e in _eps(ERR[engine, plant] * (1 + s))]) for s in range(3)]
        assert rms["per_seed"] == pytest.approx(by_hand)
        assert rms["iqm"] == pytest.approx(np.mean(sorted(by_hand)[0:3]))  # IQM of 3: their mean (n < 4)
        assert rms["expert"] == pytest.approx(np.mean([e["pos_err_rms_m"] for e in _eps(EXPERT_ERR[plant])]))
        if ERR[engine, plant] * 3 < EXPERT_ERR[plant]:  # every seed below the expert on every episode
            assert rms["poi"] == 1.0
        elif ERR[engine, plant] > EXPERT_ERR[plant]:  # every seed above it
            assert rms["poi"] == 0.0
        assert "profile" not in r
    assert rows[("pybullet",), "ideal", "mismatch"]["metrics"]["pos_err_rms_m"]["poi"] == 1.0
    assert rows[("pybullet",), "ideal", "nominal"]["metrics"]["pos_err_rms_m"]["poi"] == 0.0  # 1e-3 > 5e-4
    md = (sweep / sweep_engines.STATS_ENGINES_MD).read_text()
    assert "| env | control | trained plant | trained on | policy | seeds | evaluated on | plant |" in md
    assert "| TrackLine-v0 | residual | mismatch | pybullet+mujoco+ideal+fmu | sac | 3 | ideal | mismatch |" in md
    assert json.loads((sweep / sweep_engines.STATS_ENGINES_JSON).read_text()) == doc
    experts = json.loads((sweep / sweep_engines.EXPERT_ENGINES).read_text())["experts"]
    assert len(experts) == 4 and all(len(e["cells"]) == 6 for e in experts)  # 6 cells each


def test_a_sweep_without_engine_evaluations_writes_nothing_and_its_rows_are_as_before(tmp_path):
    from .common import REACH
    from .common import _cell as plain_cell

    root = tmp_path / "plain"
    for seed in range(2):
        plain_cell(root, f"cells/sac_{seed}", "sac", seed, 1e-3)
    cells, _ = sweep_stats.load_cells(root)
    assert sweep_engines.write_engine_stats(root, root, cells, _settings, None, print) is None
    assert sorted(p.name for p in root.iterdir()) == ["cells"]
    assert sweep_stats.row_keys_of(cells) == sweep_stats.ROW_KEYS  # no optional key differs
    assert cells[0]["config"]["randomize"] is False and cells[0]["config"]["engines"] == ["pybullet"]
    doc = sweep_report.write_sweep_stats(root, **FAST)
    assert doc["row_keys"] == list(sweep_stats.ROW_KEYS) and doc["rows"][0]["key"]["env"] == REACH


def test_the_main_table_splits_rows_by_the_engines_trained_on(sweep):
    doc = sweep_report.write_sweep_stats(sweep, **FAST)
    trained_on = sorted(tuple(r["key"]["engines"]) for r in doc["rows"])
    assert trained_on == [("pybullet",), ("pybullet", "mujoco", "ideal", "fmu")]
    md = (sweep / "stats.md").read_text()
    assert "| env | control | plant | trained on | policy | seeds |" in md
    assert "| pybullet+mujoco+ideal+fmu | sac | 3 |" in md


def test_cells_that_differ_only_in_the_residual_fraction_share_one_expert_and_are_two_rows(tmp_path):
    """The expert's residual is zero, so its episodes do not depend on residual_fraction: one expert
    evaluation (sweep_bench.expert_groups, from the cells' own settings, without that key) and per
    engine; the statistics split the rows by it."""
    from cobot7_agents import sweep_bench

    root = tmp_path / "sweep"
    per = [0.25] * 6 + [0.0]
    for seed in range(2):
        for name, frac in (("one", 0.25), ("per", per)):
            _cell(root, f"cells/{name}_{seed}", seed, ("pybullet",))
            path = root / "cells" / f"{name}_{seed}" / "result.json"
            res = json.loads(path.read_text())
            res["config"]["env_kwargs"]["residual_fraction"] = frac
            res["evaluation"]["env_kwargs"]["residual_fraction"] = frac
            path.write_text(json.dumps(res))
    cells, _ = sweep_stats.load_cells(root)
    groups = sweep_bench.expert_groups(root, cells)
    assert len(groups) == 1 and len(groups[0][2]) == 4
    assert "residual_fraction" not in groups[0][1]["env_kwargs"]
    seen = []

    def expert(settings):
        seen.append(settings)
        return _eps(EXPERT_ERR["mismatch" if "payload_mass" in settings["env_kwargs"] else "nominal"])

    doc = sweep_engines.write_engine_stats(root, root, cells, sweep_bench._settings, expert, lambda *_: None, **FAST)
    assert len(seen) == len(ENGINES) * 2 and all("residual_fraction" not in s["env_kwargs"] for s in seen)
    assert sorted({json.dumps(r["key"]["residual_fraction"]) for r in doc["rows"]}) == sorted(["0.25", json.dumps(per)])
    md = (root / "stats_engines.md").read_text()
    assert "| residual (of tau_max) |" in md and "| 0.25, 0 on joint 7 |" in md
