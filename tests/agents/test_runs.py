"""cobot7_agents.runs: the run directory's files, checkpoint records and segments, and the path
errors the CLI prints as one line."""
from __future__ import annotations

import json

import numpy as np
import pytest

from cobot7_agents import locking, runs

def test_path_errors_read_as_one_line_and_name_the_file(tmp_path):
    missing = runs.missing_path("--data", tmp_path / "x.npz", "no such file")
    taken = runs.occupied_path("--out", tmp_path, "already holds a run")
    assert isinstance(missing, FileNotFoundError) and isinstance(taken, FileExistsError)
    assert str(missing) == f"--data {tmp_path / 'x.npz'}: no such file" and missing.filename == str(tmp_path / "x.npz")
    assert str(taken) == f"--out {tmp_path}: already holds a run" and taken.errno == 17
    assert taken.filename == str(tmp_path)  # an OSError with its filename set: the CLI's user error


def test_meta_config_and_default_run_dir(tmp_path):
    runs.write_json(tmp_path / "meta.json", {"steps": 1, "a": np.float32(0.5)})
    assert runs.update_meta(tmp_path, steps=2, b=[1]) == {"steps": 2, "a": 0.5, "b": [1]}
    assert runs.read_meta(tmp_path) == json.loads((tmp_path / "meta.json").read_text()) == {"steps": 2, "a": 0.5, "b": [1]}
    assert runs.read_meta(tmp_path / "none") == {}
    assert runs.default_run_dir("sac", "cobot7/TrackLine-v0", "residual", 1, True).as_posix() == \
        "runs/sac_trackline_residual_mismatch_s1"
    runs.write_yaml(tmp_path / "config.yaml", {"algo": "sac", "env_id": "cobot7/Reach-v0", "t": (1, 2)})
    assert runs.read_run_config(tmp_path) == {"algo": "sac", "env_id": "cobot7/Reach-v0", "t": [1, 2]}
    runs.write_yaml(tmp_path / "config.yaml", {"gamma": 0.9})
    from cobot7_env.errors import Cobot7ValueError

    with pytest.raises(Cobot7ValueError, match="expected a run's config.yaml"):
        runs.read_run_config(tmp_path)
    assert set(runs.machine()) >= {"node", "cpu", "cores", "python"}
    assert runs.provenance()["git_commit"]


def test_checkpoint_records_and_pruning(tmp_path):
    assert runs.latest_checkpoint(tmp_path) is None
    for steps in (100, 200, 300):
        for path in runs.checkpoint_files(tmp_path, steps).values():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(b"x")
    assert runs.checkpoint_steps(tmp_path) == [100, 200, 300]
    runs.prune_checkpoints(tmp_path, keep=2)
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "step_200.replay.pkl", "step_200.rng.pkl", "step_200.vecnormalize.pkl", "step_200.zip",
        "step_300.replay.pkl", "step_300.rng.pkl", "step_300.vecnormalize.pkl", "step_300.zip"]
    runs.write_json(tmp_path / "checkpoints" / "latest.json", {"steps": 300, "wall_time_s": 1.5, "model": "step_300.zip"})
    assert runs.latest_checkpoint(tmp_path) == {"steps": 300, "wall_time_s": 1.5, "exact": False,
                                                "model": tmp_path / "checkpoints" / "step_300.zip"}


def test_remove_stale_files_and_killed_segments(tmp_path):
    from cobot7_agents import runs

    ck = tmp_path / "checkpoints"
    ck.mkdir()
    for name in ("step_100.zip", "step_100.rng.pkl", "step_200.zip", "step_200.replay.pkl", ".step_300.zip.ab.tmp.zip"):
        (ck / name).write_bytes(b"x")
    (ck / "latest.json").write_text('{"steps": 100, "model": "step_100.zip"}')
    (tmp_path / ".meta.json.cd.tmp.json").write_text("{")
    (tmp_path / "notes.txt").write_text("keep")
    removed = locking.remove_stale_files(tmp_path)
    assert sorted(p.name for p in removed) == [".meta.json.cd.tmp.json", ".step_300.zip.ab.tmp.zip",
                                               "step_200.replay.pkl", "step_200.zip"]
    assert sorted(p.name for p in ck.iterdir()) == ["latest.json", "step_100.rng.pkl", "step_100.zip"]
    assert (tmp_path / "notes.txt").exists()
    runs.write_json(tmp_path / "meta.json", {"segments": []})
    assert runs.start_segment(tmp_path, 0) == 0
    runs.update_segment(tmp_path, 0, {"steps": 100}, end_step=100)
    assert runs.start_segment(tmp_path, 100) == 1  # the first one's process never said how it ended
    meta = runs.read_meta(tmp_path)
    assert meta["steps"] == 100 and [(s["start_step"], s["end_step"], s["status"]) for s in meta["segments"]] == [
        (0, 100, "killed"), (100, 100, "running")]


def test_stored_paths_are_relative_and_resolve_either_form(tmp_path):
    grid, sweep = tmp_path / "grids" / "g.yaml", tmp_path / "runs" / "sweep"
    assert runs.relative_path(grid, sweep) == "../../grids/g.yaml"
    assert runs.relative_path(sweep / "cells" / "c", sweep) == "cells/c"
    assert runs.resolve_path("../../grids/g.yaml", sweep) == grid
    assert runs.resolve_path(str(grid), tmp_path / "elsewhere") == grid  # an absolute one (before 0.2)
