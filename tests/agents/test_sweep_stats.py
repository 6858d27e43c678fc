"""cobot7_agents.sweep_stats on synthetic sweep directories (result.json cells and an expert.json
written here: tests/agents/common.py; no training), through sweep_report.write_sweep_stats."""
from __future__ import annotations

import json

import pytest

from cobot7_agents import stats, sweep_report, sweep_stats
from cobot7_env.errors import Cobot7ValueError, MissingPathError

from .common import FAST, LINE, REACH, _cell, _expert


@pytest.fixture
def sweep(tmp_path):
    root = tmp_path / "sweep"
    for seed, err in enumerate((1e-3, 2e-3, 1.5e-3)):
        _cell(root, f"cells/sac_{seed}", "sac", seed, err)          # better than the expert everywhere
        _cell(root, f"cells/td3_{seed}", "td3", seed, 0.1 * (1 + seed), success=seed > 0)  # worse
    _expert(root, (REACH, False, 0.01))
    return root


def test_rows_intervals_and_improvement_over_the_expert(sweep):
    doc = sweep_report.write_sweep_stats(sweep, **FAST)
    sac, td3 = doc["rows"]
    assert sac["key"] == {"env": REACH, "control": "task", "mismatch": False, "algo": "sac"}
    assert sac["seeds"] == [0, 1, 2] and sac["cells"] == ["cells/sac_0", "cells/sac_1", "cells/sac_2"]
    assert sac["episode_seeds"] == [0, 1, 2, 3] and sac["config"]["steps"] == 200 and "seed" not in sac["config"]
    rms = sac["metrics"]["pos_err_rms_m"]
    assert rms["per_seed"] == pytest.approx([1.15e-3, 2.3e-3, 1.725e-3])  # mean over episodes
    assert rms["iqm"] == pytest.approx(stats.iqm(rms["per_seed"]))
    assert rms["ci"][0] <= rms["iqm"] <= rms["ci"][1]
    assert rms["expert"] == pytest.approx(0.0115)  # on the rows' reset seeds 0..3, not the expert's 0..5
    assert (rms["poi"], rms["poi_ci"]) == (1.0, [1.0, 1.0])  # lower error is better
    assert td3["metrics"]["pos_err_final_m"]["poi"] == 0.0
    assert sac["metrics"]["success_rate"]["poi"] == 0.5  # both always succeed: all ties
    succ = td3["metrics"]["success_rate"]
    assert succ["per_seed"] == [0.0, 1.0, 1.0] and succ["poi"] == pytest.approx(0.5 * 2 / 3)
    curve = sac["curve"]
    assert curve["steps"] == [100, 200] and curve["runs"] == [3, 3]
    assert curve["pos_err_rms_m"]["iqm"] == pytest.approx([10 * rms["iqm"], 2 * rms["iqm"]])
    prof_s, prof_t = sac["profile"]["pos_err_rms_m"], td3["profile"]["pos_err_rms_m"]
    assert prof_s["taus"] == prof_t["taus"] and len(prof_s["taus"]) == sweep_stats.N_TAUS  # shared axis
    assert prof_s["fraction"][-1] == 1.0 and prof_t["fraction"][0] == 0.0  # errors below tau
    assert doc["plots"] == ["sample_efficiency_Reach-v0_task_nominal.png",
                            "performance_profile_Reach-v0_task_nominal.png"]
    for name in doc["plots"]:
        assert (sweep / name).read_bytes()[:4] == b"\x89PNG"
    assert json.loads((sweep / "stats.json").read_text()) == doc
    md = (sweep / "stats.md").read_text()
    assert "| env | control | plant | policy | seeds | success rate IQM [95% CI] | P(success > expert) |" in md
    assert "| Reach-v0 | task | nominal | expert | - | 1.00 | - | 1.15e-02 | - | 5.75e-03 | - |" in md
    assert "| Reach-v0 | task | nominal | sac | 3 | 1.00 [1.00, 1.00] | 0.50 [0.50, 0.50] | 1.72e-03 [" in md
    assert "300 resamples, seed 0" in md and "Skipped" not in md


@pytest.mark.slow  # a few seconds: out of the fast lane (issue 22 item 9)
def test_a_function_of_the_results_and_seed_alone(sweep, tmp_path):
    first = (sweep_report.write_sweep_stats(sweep, out=tmp_path / "a", **FAST), (tmp_path / "a" / "stats.json").read_text())
    again = sweep_report.write_sweep_stats(sweep, out=tmp_path / "b", **FAST)
    assert (tmp_path / "b" / "stats.json").read_text() == first[1] and not (sweep / "stats.json").exists()
    assert sweep_report.write_sweep_stats(sweep, out=tmp_path / "c", reps=300, band_reps=100, seed=1) != again
    # each estimate's stream is named by its row, not its place: sac alone gives the same numbers
    alone = tmp_path / "alone"
    for seed, err in enumerate((1e-3, 2e-3, 1.5e-3)):
        _cell(alone, f"s{seed}", "sac", seed, err)
    _expert(alone, (REACH, False, 0.01))
    assert sweep_report.write_sweep_stats(alone, **FAST)["rows"][0]["metrics"] == first[0]["rows"][0]["metrics"]


def test_a_resolved_run_config_is_read_as_the_row_keys(tmp_path):
    """config may be the run's config.yaml (env_id, env_kwargs.control, a command per process)."""
    root = tmp_path / "sweep"
    for seed in (0, 1):
        _cell(root, f"c{seed}", "sac", seed, 1e-3, command=f"cobot7 train --seed {seed}", n_timesteps=200,
              env_kwargs={"control": "task", "reward_type": "dense"})
        res = json.loads((root / f"c{seed}" / "result.json").read_text())
        cfg = res["config"]
        cfg["env_id"] = cfg.pop("env")
        del cfg["control"]
        (root / f"c{seed}" / "result.json").write_text(json.dumps(res))
    _cell(root, "old", "sac", 5, 1e-3)
    res = json.loads((root / "old" / "result.json").read_text())
    del res["config"]["mismatch"]
    (root / "old" / "result.json").write_text(json.dumps(res))
    doc = sweep_report.write_sweep_stats(root, **FAST)
    (row,) = doc["rows"]
    assert row["key"] == {"env": REACH, "control": "task", "mismatch": False, "algo": "sac"} and row["seeds"] == [0, 1]
    assert "command" not in row["config"] and row["config"]["env_kwargs"]["reward_type"] == "dense"
    assert doc["skipped"] == [{"path": "old", "reason": "config lacks mismatch"}]


@pytest.mark.slow  # plots each row (a few seconds): out of the fast lane
def test_residual_cells_of_another_residual_fraction_are_another_row(tmp_path):
    """env_kwargs' residual_fraction splits rows (a column and a plot-name part), per joint or not;
    cells of another control mode show "-" there."""
    root = tmp_path / "sweep"
    per = [0.25] * 6 + [0.0]
    for seed in (0, 1):
        for name, frac, err in (("one", 0.25, 1e-3), ("per", per, 2e-3)):
            _cell(root, f"{name}{seed}", "sac", seed, err, env=LINE, control="residual",
                  env_kwargs={"control": "residual", "residual_fraction": frac})
        _cell(root, f"task{seed}", "sac", seed, 3e-3)
    doc = sweep_report.write_sweep_stats(root, **FAST)
    assert "residual_fraction" in doc["row_keys"]
    rows = {json.dumps(r["key"]["residual_fraction"]): r for r in doc["rows"]}
    assert set(rows) == {"0.25", json.dumps(per), "null"}
    assert rows["0.25"]["cells"] == ["one0", "one1"] and rows[json.dumps(per)]["cells"] == ["per0", "per1"]
    assert rows[json.dumps(per)]["metrics"]["pos_err_rms_m"]["per_seed"] == pytest.approx([2.3e-3, 2.3e-3])
    md = (root / "stats.md").read_text()
    assert "| residual (of tau_max) |" in md and "| 0.25, 0 on joint 7 |" in md and "| 0.25 |" in md
    assert "Steps to 95 % success" in md and "residual_fraction" not in md  # both tables' headers
    assert any("0.25-0-on-joint-7" in name for name in doc["plots"])
    assert sweep_stats.residual_text([0.1, 0.2, 0.1, 0.1, 0.1, 0.1, 0.0]) == "0.1, 0.2 on joint 2, 0 on joint 7"
    assert sorted(doc["plots"]) == sorted(f"{kind}_{stem}.png" for kind in ("sample_efficiency", "performance_profile")
                                          for stem in ("Reach-v0_task_nominal", "TrackLine-v0_residual_nominal_0.25",
                                                       "TrackLine-v0_residual_nominal_0.25-0-on-joint-7"))


@pytest.mark.slow  # plots each row (a few seconds): out of the fast lane
def test_one_residual_fraction_beside_another_mode_is_no_row_key(tmp_path):
    """The README's grid (Reach in task mode, TrackLine residual at the configs' one fraction): the
    task cells' None is no second value, so the tables and the plot names are as before the key."""
    root = tmp_path / "sweep"
    for seed in (0, 1):
        _cell(root, f"res{seed}", "sac", seed, 1e-3, env=LINE, control="residual",
              env_kwargs={"control": "residual", "residual_fraction": 0.25})
        _cell(root, f"task{seed}", "sac", seed, 3e-3)
    doc = sweep_report.write_sweep_stats(root, **FAST)
    assert doc["row_keys"] == ["env", "control", "mismatch", "algo"]
    assert sorted(doc["plots"]) == sorted(f"{kind}_{stem}.png" for kind in ("sample_efficiency", "performance_profile")
                                          for stem in ("Reach-v0_task_nominal", "TrackLine-v0_residual_nominal"))
    assert "residual (of tau_max)" not in (root / "stats.md").read_text()
    # a residual cell without the key trained at the env's default: another fraction, another row
    for seed in (0, 1):
        _cell(root, f"dflt{seed}", "sac", seed, 2e-3, env=LINE, control="residual", env_kwargs={"control": "residual"})
    doc = sweep_report.write_sweep_stats(root, **FAST)
    assert "residual_fraction" in doc["row_keys"]
    rows = {json.dumps(r["key"]["residual_fraction"]): r["cells"] for r in doc["rows"]}
    assert rows == {"0.25": ["res0", "res1"], "0.1": ["dflt0", "dflt1"], "null": ["task0", "task1"]}


def test_rows_that_cannot_be_compared_are_errors(tmp_path):
    with pytest.raises(MissingPathError, match="--sweep"):
        sweep_report.write_sweep_stats(tmp_path / "none")
    (tmp_path / "empty").mkdir()
    with pytest.raises(Cobot7ValueError, match="no finished cell"):
        sweep_report.write_sweep_stats(tmp_path / "empty")
    assert list((tmp_path / "empty").iterdir()) == []

    def sweep(name, *cells, expert=((REACH, False, 0.01),)):
        root = tmp_path / name
        for i, (seed, kw) in enumerate(cells):
            _cell(root, f"c{i}", "sac", seed, 1e-3, **kw)
        _expert(root, *expert)
        return root

    steps = sweep("steps", (0, {}), (1, {"steps": 400}))
    with pytest.raises(Cobot7ValueError, match="differ in config key 'steps'"):
        sweep_report.write_sweep_stats(steps, **FAST)
    split = sweep_report.write_sweep_stats(steps, out=tmp_path / "split", row_keys=(*sweep_stats.ROW_KEYS, "steps"),
                                         **FAST)
    assert [r["key"]["steps"] for r in split["rows"]] == [200, 400]
    assert split["plots"][0] == "sample_efficiency_Reach-v0_task_nominal_200.png"
    with pytest.raises(Cobot7ValueError, match="seed appears twice"):
        sweep_report.write_sweep_stats(sweep("dup", (0, {}), (0, {})), **FAST)
    with pytest.raises(Cobot7ValueError, match="different reset seeds"):
        sweep_report.write_sweep_stats(sweep("eps", (0, {}), (1, {"seeds": range(1, 5)})), **FAST)
    with pytest.raises(Cobot7ValueError, match=r"no episode with reset seed \[6, 7\]"):
        sweep_report.write_sweep_stats(sweep("lack", (0, {"seeds": range(8)})), **FAST)
    with pytest.raises(Cobot7ValueError, match="2 experts apply"):
        sweep_report.write_sweep_stats(sweep("two", (0, {}), expert=[(REACH, False, 1.0)] * 2), **FAST)
    with pytest.raises(MissingPathError, match="--expert"):
        sweep_report.write_sweep_stats(steps, expert=tmp_path / "no.json")
    (steps / "expert.json").write_text(json.dumps({"experts": [{"config": {}, "episodes": [{"seed": 0}]}]}))
    with pytest.raises(Cobot7ValueError, match="lacks or has a bad 'success'"):
        sweep_report.write_sweep_stats(steps, row_keys=(*sweep_stats.ROW_KEYS, "steps"), **FAST)
    assert not (steps / "stats.json").exists()


@pytest.mark.slow  # plots each row (a few seconds): out of the fast lane
def test_a_late_checkpoint_is_filed_under_its_multiple_of_checkpoint_freq(tmp_path):
    """Checkpoints come at the first episode boundary after each multiple of checkpoint_freq: a
    seed whose episodes ended early takes them later (121, 221), a Ctrl-C adds one (250) or takes
    one before the first multiple (60). The curve has one point per multiple, over every seed."""
    root = tmp_path / "sweep"
    _cell(root, "cells/sac_0", "sac", 0, 1e-3, checkpoint_freq=100)
    _cell(root, "cells/sac_1", "sac", 1, 1e-3, checkpoint_freq=100, checkpoints=((121, 10.0), (221, 2.0)))
    _cell(root, "cells/sac_2", "sac", 2, 1e-3, checkpoint_freq=100,
          checkpoints=((60, 50.0), (100, 10.0), (200, 2.0), (250, 1.5)))
    _expert(root, (REACH, False, 0.01))
    (row,) = sweep_report.write_sweep_stats(root, **FAST)["rows"]
    rms = row["metrics"]["pos_err_rms_m"]
    assert row["curve"]["steps"] == [100, 200] and row["curve"]["runs"] == [3, 3]
    assert row["curve"]["pos_err_rms_m"]["iqm"] == pytest.approx([10 * rms["iqm"], 2 * rms["iqm"]])
    assert sweep_stats.checkpoint_step(221, 100) == 200 and sweep_stats.checkpoint_step(221, None) == 221


def test_a_config_file_reads_relative_to_the_sweep_in_either_form(tmp_path):
    """Results written before 0.2 hold the config file's absolute path, later ones its path relative
    to the sweep: the same file is the same row config."""
    root = tmp_path / "sweep"
    config = tmp_path / "configs" / "sac_reach.yaml"
    _cell(root, "cells/old", "sac", 0, 1e-3, config_file=str(config))
    _cell(root, "cells/new", "sac", 1, 1e-3, config_file="../configs/sac_reach.yaml")
    (row,) = sweep_report.write_sweep_stats(root, **FAST)["rows"]
    assert row["seeds"] == [0, 1] and row["config"]["config_file"] == "../configs/sac_reach.yaml"


def test_cells_with_nominal_episodes_are_another_row(tmp_path):
    """env_kwargs' randomize nominal_probability splits rows (a column, a plot-name part); the
    cells without it show "-" there and keep their plot names."""
    root = tmp_path / "sweep"
    ranges = {"payload_mass": [0.0, 3.0]}
    for seed in (0, 1):
        for name, extra, err in (("plain", {}, 1e-3), ("nom", {"nominal_probability": 0.25}, 2e-3)):
            _cell(root, f"{name}{seed}", "sac", seed, err, env=LINE, control="residual",
                  env_kwargs={"control": "residual", "randomize": {**ranges, **extra}})
    doc = sweep_report.write_sweep_stats(root, **FAST)
    assert "nominal_probability" in doc["row_keys"]
    rows = {json.dumps(r["key"]["nominal_probability"]): r for r in doc["rows"]}
    assert set(rows) == {"0.25", "null"}
    assert rows["0.25"]["cells"] == ["nom0", "nom1"] and rows["null"]["cells"] == ["plain0", "plain1"]
    assert rows["0.25"]["metrics"]["pos_err_rms_m"]["per_seed"] == pytest.approx([2.3e-3, 2.3e-3])
    md = (root / "stats.md").read_text()
    assert "| nominal episodes |" in md and "| 0.25 |" in md and "| - |" in md
    stems = {name.split("_", 2)[-1] for name in doc["plots"]}
    assert stems == {"TrackLine-v0_residual_nominal.png", "TrackLine-v0_residual_nominal_nominal-episodes-0.25.png"}
