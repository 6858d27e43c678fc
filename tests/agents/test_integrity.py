"""cobot7_agents.integrity: the newest checkpoint that verifies (by its record's sha256, or an old
run's by its structure), whatever latest.json says; and what a resume may remove (only this
program's temporary files and the checkpoints a kill cut short)."""
from __future__ import annotations

import json
import pickle
import zipfile

import pytest

from cobot7_agents import integrity, locking, runs


def _checkpoint(run_dir, steps, record=True, kinds=("model", "replay_buffer", "rng")):
    """The files of a checkpoint as RunCheckpointCallback writes them (a real zip, real pickles, the
    .rng.pkl last with the record of the others unless not ``record``: an old run's); returns the
    record latest.json would hold."""
    files = runs.checkpoint_files(run_dir, steps)
    files["model"].parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(files["model"], "w") as zf:
        zf.writestr("data", json.dumps({"steps": steps}) * 50)
    rec = {"steps": steps, "wall_time_s": steps / 10, "exact": True, "model": files["model"].name}
    for kind in kinds[1:]:
        if kind != "rng":
            files[kind].write_bytes(pickle.dumps({"steps": steps, "x": list(range(300))}))
            rec[kind] = files[kind].name
    if "rng" in kinds:
        stored = integrity.stored_record(rec, files["model"].parent) if record else None
        files["rng"].write_bytes(pickle.dumps({"boundary": True, "x": list(range(50)), "record": stored}))
        rec["rng"] = files["rng"].name
    return integrity.stored_record(rec, files["model"].parent) if record else rec


def _truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _flip(path):  # one bit, the length kept: only a checksum sees it in a pickle
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 1
    path.write_bytes(bytes(data))


LATEST = {  # latest.json variants: its text, or None (missing)
    "missing": None, "empty": "", "truncated": '{"steps": 3', "not json": "\x00\xff garbage",
    "a list": "[300]", "no steps": '{"model": "step_300.zip"}', "steps not a number": '{"steps": "x", "model": "m"}',
    "a path outside": '{"steps": 300, "model": "../../etc/passwd"}', "names a missing one": '{"steps": 900, '
    '"model": "step_900.zip"}', "older": "OLDER",
}


@pytest.mark.parametrize("variant", LATEST)
def test_a_broken_latest_json_resumes_from_the_newest_verified_checkpoint(tmp_path, variant):
    for steps in (100, 200):
        older = _checkpoint(tmp_path, steps)
    newest = _checkpoint(tmp_path, 300)
    text = LATEST[variant]
    if text is not None:
        (tmp_path / "checkpoints" / "latest.json").write_text(json.dumps(older) if text == "OLDER" else text)
    found = integrity.scan(tmp_path)
    assert found.chosen["steps"] == 300 and found.how == "sha256" and found.stored == newest
    assert found.skipped == [(900, "step_900.zip missing")] if variant == "names a missing one" else not found.skipped
    assert found.latest is not None and not found.cut_short
    line = integrity.describe(tmp_path, found)
    assert line.startswith(f"--resume {tmp_path}: resuming from step_300 (sha256 verified); ") and "\n" not in line
    assert line.endswith("; rewritten")
    assert locking.remove_stale_files(tmp_path, found) == []  # every checkpoint stays


@pytest.mark.parametrize("damage, why", [
    ("truncate model", "step_300.zip: sha256 differs from its record (corrupt or truncated)"),
    ("flip a bit of the replay buffer", "step_300.replay.pkl: sha256 differs from its record"),
    ("delete the rng", "step_300.rng.pkl missing"),
    ("truncate the rng", "step_300.rng.pkl: sha256 differs from its record"),
    ("empty model", "step_300.zip: sha256 differs"),
    ("no latest.json, truncate the rng", "step_300.rng.pkl: truncated or garbled (UnpicklingError)"),
    ("no latest.json, flip a bit of the model", "step_300.zip: sha256 differs from its record"),
])
def test_a_damaged_newest_checkpoint_is_skipped_and_kept(tmp_path, damage, why):
    _checkpoint(tmp_path, 200)
    runs.write_json(tmp_path / "checkpoints" / "latest.json", _checkpoint(tmp_path, 300))
    files = runs.checkpoint_files(tmp_path, 300)
    if damage.startswith("no latest.json"):
        (tmp_path / "checkpoints" / "latest.json").unlink()
    {"truncate model": lambda: _truncate(files["model"]), "flip a bit of the replay buffer":
     lambda: _flip(files["replay_buffer"]), "delete the rng": files["rng"].unlink,
     "truncate the rng": lambda: _truncate(files["rng"]), "empty model": lambda: files["model"].write_bytes(b""),
     "no latest.json, truncate the rng": lambda: _truncate(files["rng"]),
     "no latest.json, flip a bit of the model": lambda: _flip(files["model"])}[damage]()
    found = integrity.scan(tmp_path)
    assert found.chosen["steps"] == 200 and [s for s, _ in found.skipped] == [300]
    assert found.skipped[0][1].startswith(why)
    assert found.latest == ("missing" if damage.startswith("no latest.json") else "names step_300")
    assert locking.remove_stale_files(tmp_path, found) == [] and files["model"].exists()  # recorded: kept


def test_an_old_run_without_records_verifies_by_structure(tmp_path):
    """Checkpoints written before the records: the zip's CRCs and the pickles' STOP decide, with
    latest.json's files or, without it, those on disk with the rng.pkl written last."""
    for steps in (100, 200, 300):
        rec = _checkpoint(tmp_path, steps, record=False)
    (tmp_path / "checkpoints" / "latest.json").write_text(json.dumps(rec))
    found = integrity.scan(tmp_path)
    assert found.chosen["steps"] == 300 and found.how == "structure" and found.latest is None
    assert integrity.describe(tmp_path, found) is None  # the usual resume: nothing to say
    _truncate(runs.checkpoint_files(tmp_path, 300)["replay_buffer"])
    found = integrity.scan(tmp_path)
    assert found.chosen["steps"] == 200 and found.skipped[0][1].startswith("step_300.replay.pkl: truncated")
    (tmp_path / "checkpoints" / "latest.json").unlink()
    _truncate(runs.checkpoint_files(tmp_path, 200)["model"])
    found = integrity.scan(tmp_path)
    assert found.chosen["steps"] == 100 and found.latest == "missing"
    assert found.skipped[1][1].startswith("step_200.zip: truncated or not a zip")
    assert found.cut_short == []  # nothing recorded says where the run was: nothing is removed


def test_only_a_checkpoint_cut_short_and_our_temporary_files_are_removed(tmp_path):
    _checkpoint(tmp_path, 100)
    runs.write_json(tmp_path / "checkpoints" / "latest.json", _checkpoint(tmp_path, 200))
    _checkpoint(tmp_path, 300, record=False, kinds=("model", "replay_buffer"))  # killed before its rng.pkl
    ours = [tmp_path / ".meta.json.0a1b2c3d.tmp.json", tmp_path / "checkpoints" / ".step_300.zip.9f8e7d6c.tmp.zip",
            tmp_path / "monitor" / ".0.monitor.csv.ab.tmp.csv", tmp_path / ".write-test.k2_x9a.tmp"]
    users = [tmp_path / ".notes.tmp.txt", tmp_path / ".meta.json.tmp.json", tmp_path / "notes.tmp",
             tmp_path / ".meta.json.0a1b2c3d.tmp.txt", tmp_path / "checkpoints" / ".x.tmp",
             tmp_path / ".a.b.ab.tmp", tmp_path / "checkpoints" / "step_x.zip"]
    for p in ours + users:
        p.parent.mkdir(exist_ok=True)
        p.write_text("x")
    (tmp_path / ".dir.zip.ab.tmp.zip").mkdir()  # a directory is never a temporary file
    found = integrity.scan(tmp_path)
    assert found.chosen["steps"] == 200 and found.cut_short == [300]
    assert "step_300 (no step_300.rng.pkl (its writing was cut short); removed)" in \
        integrity.describe(tmp_path, found)
    removed = locking.remove_stale_files(tmp_path, found)
    assert sorted(removed) == sorted(ours + [runs.checkpoint_files(tmp_path, 300)[k] for k in ("model", "replay_buffer")])
    assert all(p.exists() for p in users) and (tmp_path / ".dir.zip.ab.tmp.zip").is_dir()
    assert runs.checkpoint_steps(tmp_path) == [100, 200]


def test_no_checkpoint_verifying_is_said_and_a_first_one_cut_short_is_not_work(tmp_path):
    _checkpoint(tmp_path, 100)
    _truncate(runs.checkpoint_files(tmp_path, 100)["model"])
    found = integrity.scan(tmp_path)
    assert found.chosen is None and found.verified_none and found.latest == "missing"
    assert integrity.describe(tmp_path, found).startswith(f"--resume {tmp_path}: no checkpoint verifies; skipped step_100")
    # a new run killed while writing its first checkpoint (meta.json: 0 steps): nothing to resume, nothing kept
    other = tmp_path / "other"
    runs.write_json(other / "meta.json", {"steps": 0, "segments": []})
    _checkpoint(other, 100, record=False, kinds=("model",))
    found = integrity.scan(other)
    assert found.chosen is None and not found.verified_none and found.cut_short == [100]


def test_a_garbled_meta_json_is_one_error_naming_the_file(tmp_path):
    from cobot7_env.errors import Cobot7ValueError

    for text in ('{"steps": 1', "[]", "\xff", ""):
        (tmp_path / "meta.json").write_text(text, encoding="latin-1")
        with pytest.raises(Cobot7ValueError) as err:
            runs.read_meta(tmp_path)
        assert str(err.value).startswith(f"{tmp_path / 'meta.json'}: expected a run's meta.json (a JSON object), got ")
        assert "\n" not in str(err.value)
