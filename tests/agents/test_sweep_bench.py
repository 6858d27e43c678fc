"""``cobot7 bench --sweep DIR`` (cobot7_agents.sweep_bench) on a real tiny sweep (test_sweep's grid:
2 algorithms x 2 seeds x 300 steps): the expert on the cells' own evaluation episodes, expert.json,
the statistics and plots; bad input is one error line."""
from __future__ import annotations

import json
import shutil

import pytest

pytestmark = pytest.mark.slow  # every test benches a trained sweep
pytest.importorskip("stable_baselines3")

from cobot7_agents import sweep_bench  # noqa: E402
from cobot7_agents.manifest import CELLS, MANIFEST  # noqa: E402

from .common import REACH  # noqa: E402
from .test_sweep import TINY, _sweep  # noqa: E402

PNGS = ["performance_profile_Reach-v0_task_nominal.png", "sample_efficiency_Reach-v0_task_nominal.png"]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep_bench")
    (root / "grid.yaml").write_text(TINY)
    rc, _ = _sweep(root / "grid.yaml", root / "out")
    assert rc == 0
    return root / "out"


@pytest.fixture
def fast(monkeypatch):
    """Fewer bootstrap resamples (the estimators are tested in test_stats)."""
    real = sweep_bench.write_sweep_stats
    monkeypatch.setattr(sweep_bench, "write_sweep_stats",
                        lambda *a, **kw: real(*a, **{**kw, "reps": 500, "band_reps": 100}))


def _results(out) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / CELLS).glob("*/result.json"))]


def test_bench_over_a_sweep_writes_the_expert_the_statistics_and_the_plots(sweep, tmp_path, capsys, fast):
    from cobot7_env.cli import main

    out = tmp_path / "bench"
    assert main(["bench", "--sweep", str(sweep), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == sorted(["expert.json", "stats.json", "stats.md", *PNGS])
    assert not (sweep / "expert.json").exists() and not (sweep / "stats.json").exists()  # --out only
    lines = captured.out.splitlines()
    assert lines[0] == str(out / "stats.md") and lines[1] == ""
    assert "\n".join(lines[2:]) + "\n" == (out / "stats.md").read_text()
    assert captured.err.startswith(f"expert on {REACH} task nominal: 2 episodes (reset seeds 1000..1001)")

    (expert,) = json.loads((out / "expert.json").read_text())["experts"]
    results = _results(sweep)
    assert expert["config"] == {"env": REACH, "control": "task", "mismatch": False}
    assert expert["evaluation"] == {k: results[0]["evaluation"][k] for k in sweep_bench.SETTINGS}
    assert expert["evaluation"]["max_episode_steps"] == 20 and len(expert["cells"]) == 4
    cell_seeds = {tuple(e["seed"] for e in r["final"]["episodes"]) for r in results}
    assert cell_seeds == {(1000, 1001)} and [e["seed"] for e in expert["episodes"]] == [1000, 1001]
    assert set(expert["episodes"][0]) == set(results[0]["final"]["episodes"][0])  # a cell's episode fields

    doc = json.loads((out / "stats.json").read_text())
    assert [r["key"]["algo"] for r in doc["rows"]] == ["sac", "td3"] and sorted(doc["plots"]) == sorted(PNGS)
    for row in doc["rows"]:
        assert row["seeds"] == [0, 1] and row["episode_seeds"] == [1000, 1001] and row["expert"] == expert["config"]
        for m in row["metrics"].values():
            assert m["expert"] is not None and 0.0 <= m["poi"] <= 1.0 and m["ci"][0] <= m["iqm"] <= m["ci"][1]
        assert row["curve"]["steps"] == [100, 200]
    rms = [e["pos_err_rms_m"] for e in expert["episodes"]]
    assert doc["rows"][0]["metrics"]["pos_err_rms_m"]["expert"] == pytest.approx(sum(rms) / 2)
    assert "| Reach-v0 | task | nominal | expert | - |" in (out / "stats.md").read_text()


def test_by_default_it_writes_into_the_sweep_directory(sweep, tmp_path, capsys, fast):
    from cobot7_env.cli import main

    copy = tmp_path / "copy"  # the cells' result.json files and the manifest, not the run directories
    for p in [sweep / MANIFEST, *sorted((sweep / CELLS).glob("*/result.json"))]:
        (copy / p.parent.relative_to(sweep)).mkdir(parents=True, exist_ok=True)
        shutil.copy(p, copy / p.relative_to(sweep))
    assert main(["bench", "--sweep", str(copy)]) == 0
    assert capsys.readouterr().out.startswith(f"{copy / 'stats.md'}\n")
    assert {"expert.json", "stats.json", "stats.md", *PNGS} <= {p.name for p in copy.iterdir()}


def _mixed(sweep, root):
    """A copy of the sweep's results where one cell was evaluated from another reset seed."""
    copy = root / "mixed"
    for i, p in enumerate([sweep / MANIFEST, *sorted((sweep / CELLS).glob("*/result.json"))]):
        dest = copy / p.relative_to(sweep)
        dest.parent.mkdir(parents=True, exist_ok=True)
        if i == 4:
            res = json.loads(p.read_text())
            res["evaluation"]["seed"] = 2000
            for j, e in enumerate(res["final"]["episodes"]):
                e["seed"] = 2000 + j
            dest.write_text(json.dumps(res))
        else:
            shutil.copy(p, dest)
    return copy


@pytest.mark.parametrize("argv, message", [
    (["--sweep", "{empty}"], "--sweep {empty}: no manifest.json there (not a cobot7 sweep directory)"),
    (["--sweep", "{none}"], "--sweep {none}: no manifest.json there (not a cobot7 sweep directory)"),
    (["--sweep", "{nocells}"], "--sweep {nocells}: no finished cell (a result.json with final episodes)"),
    (["--sweep", "{old}", "--out", "{out}"], "{old}/cells/sac_reach_task_s0-"),
    (["--sweep", "{sweep}", "--episodes", "3", "--out", "{out}"],
     "--sweep {sweep}: --episodes: not with --sweep (the expert runs with the cells' own evaluation settings"),
    (["--sweep", "{sweep}", "--runs", "runs", "--seed", "1000", "--out", "{out}"],
     "--sweep {sweep}: --runs, --seed: not with"),
    (["--sweep", "{mixed}", "--out", "{out}"], "--sweep {mixed}: cells cells/sac_reach_task_s0-"),
])
def test_bad_input_is_one_error_line_and_writes_nothing(sweep, tmp_path, capsys, monkeypatch, argv, message):
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    paths = {"empty": tmp_path / "empty", "none": tmp_path / "none", "sweep": sweep, "out": tmp_path / "out",
             "mixed": _mixed(sweep, tmp_path), "nocells": tmp_path / "nocells", "old": _mixed(sweep, tmp_path / "o")}
    paths["empty"].mkdir()
    paths["nocells"].mkdir()
    shutil.copy(sweep / MANIFEST, paths["nocells"])
    for p in (paths["old"] / CELLS).glob("*/result.json"):  # a result.json without its evaluation settings
        p.write_text(json.dumps({k: v for k, v in json.loads(p.read_text()).items() if k != "evaluation"}))
    assert main(["bench", *(a.format(**paths) for a in argv)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cobot7 bench: error: {message.format(**paths)}"), err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not paths["out"].exists() and list(paths["empty"].iterdir()) == []
    assert [p.name for p in paths["nocells"].iterdir()] == [MANIFEST]
    if "old" in argv[1]:
        assert "(evaluation missing): not a result of this version's cobot7 sweep; rerun the sweep" in err
    if "mixed" in argv[1]:
        assert "(seed: 1000 vs 2000)" in err and "bench them as separate sweeps" in err
