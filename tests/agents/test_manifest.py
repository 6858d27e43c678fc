"""cobot7_agents.manifest: the progress lines, ``--status`` (a killed sweep's cells shown as
stopped, at their checkpoints' steps) and the live block redrawn in place."""
from __future__ import annotations

import io
import json

from cobot7_agents import manifest, runs


def _cell(name, state, steps, target=1000, **kw):
    return {"name": name, "hash": name * 4, "params": {"algo": "sac", "seed": int(name[-1])}, "state": state,
            "steps": steps, "target": target, "phase": kw.pop("phase", "training" if state == "running" else None),
            "rate": kw.pop("rate", None), "error": kw.pop("error", None), "summary": kw.pop("summary", None), **kw}


CELLS = [_cell("c0", "done", 1000, summary={"success": 0.5, "pos_err_rms_m": 0.01, "pos_err_final_m": 0.002,
                                             "train_s": 1.0, "eval_s": 0.1}),
         _cell("c1", "running", 250, rate=50.0, pid=123), _cell("c2", "pending", 0),
         _cell("c3", "failed", 200, error="worker died (killed by signal SIGKILL)")]


def test_progress_lines():
    assert [manifest.duration(s) for s in (None, 5, 65, 3 * 3600 + 7 * 60)] == ["?", "5s", "1m05s", "3h07m"]
    assert manifest.cell_line(CELLS[1]) == "  c1  250/1000 steps  50 steps/s  ETA 15s"
    assert manifest.cell_line({**CELLS[1], "phase": "evaluating"}) == "  c1  250/1000 steps  evaluating"
    # remaining steps (750 + 1000 + 800) over the running cells' rate
    assert manifest.summary_line(CELLS, elapsed=61) == (
        "sweep: 1/4 done, 1 running, 1 pending, 1 failed, ETA 51s; 1450/4000 steps at 50 steps/s; elapsed 1m01s")
    assert manifest.summary_line(CELLS[:1]) == "sweep: 1/1 done, 0 running, 0 pending, 0 failed; 1000/1000 steps"


def test_status_of_a_sweep_that_is_gone(tmp_path):
    out = tmp_path / "sweep"
    manifest.write_manifest(out, {"grid": "g.yaml", "pid": 123, "axes": ["seed"], "cells": [dict(c) for c in CELLS]})
    data = json.loads((out / manifest.MANIFEST).read_text())
    assert data["counts"] == {"pending": 1, "running": 1, "done": 1, "failed": 1} and data["updated"]
    # the running cell's checkpoint on disk is newer than the manifest's steps
    latest = out / manifest.CELLS / "c1" / runs.CHECKPOINTS / runs.LATEST
    runs.write_json(latest, {"steps": 400, "model": "step_400.zip"})
    lines = manifest.status_text(out).splitlines()
    assert "no sweep is running it" in lines[0]
    assert lines[1].split() == ["state", "steps", "cell", "seed", "result"]
    assert lines[2].split()[:4] == ["done", "1000/1000", "c0", "0"] and "success 0.50" in lines[2]
    assert lines[3].split() == ["stopped", "400/1000", "c1", "1", "resumes", "from", "its", "checkpoint"]
    assert lines[4].split() == ["pending", "0/1000", "c2", "2"]
    assert lines[5].endswith("worker died (killed by signal SIGKILL)") and lines[5].startswith("failed")
    assert lines[-1].startswith("sweep: 1/4 done, 0 running, 2 pending, 1 failed")


def test_live_block_is_redrawn_in_place_and_plain_output_is_periodic():
    live = io.StringIO()
    d = manifest.Display(live, live=True)
    d.update(["a", "sum"])
    d.event("done x")
    d.update(["sum2"], force=True)
    d.close("final")
    assert live.getvalue() == "a\nsum\n\x1b[2F\x1b[Jdone x\nsum2\n\x1b[1F\x1b[Jfinal\n"
    plain = io.StringIO()
    d = manifest.Display(plain, live=False, every_s=3600)
    d.update(["a", "sum"])  # not yet: every hour
    d.event("done x")
    d.update(["b", "sum"], force=True)
    d.close("final")
    assert plain.getvalue() == "done x\nb\nsum\nfinal\n"


def test_status_names_the_grid_from_its_path_relative_to_the_sweep(tmp_path):
    out = tmp_path / "runs" / "sweep"
    manifest.write_manifest(out, {"grid": "../../grid.yaml", "pid": None, "axes": [], "cells": []})
    assert manifest.status_text(out).splitlines()[0].startswith(f"{out}: 0 cells of {tmp_path / 'grid.yaml'};")


# --- a manifest that is not one: one error naming the file (issue 23, item 2) --------------------

import pytest  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from cobot7_env.errors import Cobot7ValueError  # noqa: E402

_JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
                     lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
                     max_leaves=6)
_CELL = st.fixed_dictionaries(
    {"name": st.text("ab", min_size=1, max_size=3), "hash": st.just("h"), "state": st.sampled_from(manifest.STATES),
     "target": st.integers(1, 100), "params": st.just({"seed": 0})},
    optional={"steps": _JSON, "rate": _JSON, "phase": _JSON, "error": _JSON,
              "summary": _JSON | st.fixed_dictionaries({k: _JSON | st.floats(0, 1) for k in manifest.SUMMARY_KEYS})})


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("sweep")


@settings(max_examples=25, deadline=None)
@given(doc=st.fixed_dictionaries({"cells": st.lists(_CELL, max_size=3)},
                                 optional={"axes": _JSON | st.just(["seed"]), "grid": _JSON, "outside_grid": _JSON})
       | _JSON)
def test_property_any_json_is_a_status_or_one_error(sweep_dir, doc):
    """Whatever JSON the manifest holds (valid cells with odd optional values, or anything at all),
    --status prints it or raises a Cobot7ValueError naming the file: never a KeyError or a TypeError."""
    out = sweep_dir
    (out / manifest.MANIFEST).write_text(json.dumps(doc))
    try:
        assert isinstance(manifest.status_text(out), str)
    except Cobot7ValueError as exc:
        assert str(exc).startswith(f"{out / manifest.MANIFEST}: not a sweep manifest (")
