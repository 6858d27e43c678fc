"""A hostile user's run over issue 23 item 3 (resume never throws work away): broken latest.json
variants, damaged checkpoints (new and old runs), stray files in the run directory, and broken or
mismatched runs under ``cobot7 bench``.

    python benchmarks/fuzz_resume.py > FUZZ.md      (about 5 min; needs the rl extra)

Each resume case is a copy of one tiny SAC run stopped at 350 steps (checkpoints at 200 and 305),
damaged, then resumed with ``cobot7_agents.train.train(..., resume=True)`` in this process; each is
judged (the checkpoint it resumed from, the stderr line, what the resume removed: training's own
pruning of old checkpoints is not counted). Prints a Markdown table, one row a case.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import torch

torch.set_num_threads(1)
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from cobot7_agents import bench, locking, runs  # noqa: E402

_remove = locking.remove_stale_files
REMOVED: list = []


def _recording(run_dir, found=None):  # what the resume removed (training's own pruning is not that)
    out = _remove(run_dir, found)
    REMOVED.extend(out)
    return out


locking.remove_stale_files = _recording
from cobot7_agents.train import train  # noqa: E402

LINE, REACH = "cobot7/TrackLine-v0", "cobot7/Reach-v0"
HP = {"learning_starts": 50, "buffer_size": 5000, "batch_size": 32, "policy_kwargs": {"net_arch": [16]}}
KW = dict(control="residual", seed=2, progress_bar=False, hyperparams=HP, env_kwargs={"max_episode_steps": 20},
          checkpoint_freq=100, log=lambda *_: None)
ROOT = Path(tempfile.mkdtemp(prefix="fuzz-resume-"))
rows = []


class Crash(BaseCallback):
    def _on_step(self):
        if self.num_timesteps >= 350:
            raise RuntimeError("crash")
        return True


base = ROOT / "base"
with contextlib.suppress(RuntimeError):
    train("sac", LINE, steps=1000, out=base, callbacks=[Crash()], **KW)
STEPS = runs.checkpoint_steps(base)  # [200, 300]
NEW, OLD = STEPS[-1], STEPS[-2]
ck = base / "checkpoints"


def case(cls, name, damage, expect):
    d = ROOT / f"{cls}-{len(rows)}"
    shutil.copytree(base, d)
    damage(d, d / "checkpoints")
    REMOVED.clear()
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            train("sac", LINE, steps=NEW + 40, out=d, resume=True, **KW)
        meta = runs.read_meta(d)
        out = f"resumed from {meta['segments'][-1]['start_step']}, finished at {meta['steps']}"
    except Exception as exc:  # noqa: BLE001
        out = f"{type(exc).__name__}: {exc}"
    line = [ln for ln in err.getvalue().splitlines() if ln.startswith("--resume")]
    gone = sorted(str(p.relative_to(d)) for p in REMOVED)
    text = out + (f"; stderr: `{line[0]}`" if line else "") + (f"; removed {gone}" if gone else "")
    ok = expect(out, gone, d)
    rows.append((cls, name, text.replace(str(d), "RUN").replace("|", "/"), "yes" if ok else "**NO**"))


def latest(text):
    def damage(d, c):
        p = c / "latest.json"
        p.unlink()
        if text is not None:
            p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return damage


def resumed(steps):
    return lambda out, gone, d: out.startswith(f"resumed from {steps},") and not gone


A = [("missing", None), ("empty", ""), ("truncated", '{"steps": 3'), ("binary garbage", b"\x00\xff\xfe"),
     ("a JSON list", "[300]"), ("no steps", '{"model": "step_300.zip"}'), ("steps a string", '{"steps": "x"}'),
     ("a path outside checkpoints/", '{"steps": 300, "model": "../../../etc/passwd"}'),
     ("names a missing step_900", '{"steps": 900, "model": "step_900.zip"}'),
     ("names the older checkpoint", "OLDER"), ("NaN steps", '{"steps": NaN, "model": "step_300.zip"}')]
for name, text in A:
    if text == "OLDER":
        text = json.dumps({"steps": OLD, "model": f"step_{OLD}.zip"})
    case("latest.json", name, latest(text), resumed(NEW))


def trunc(kind, frac=0.5, steps=None):
    def damage(d, c):
        p = runs.checkpoint_files(d, steps or NEW)[kind]
        p.write_bytes(p.read_bytes()[: int(p.stat().st_size * frac)])
    return damage


def flip(kind):
    def damage(d, c):
        p = runs.checkpoint_files(d, NEW)[kind]
        b = bytearray(p.read_bytes())
        b[len(b) // 2] ^= 1
        p.write_bytes(bytes(b))
    return damage


def legacy(d, c):  # a run from before the records: no record in the rng.pkl files, no sha256 in latest.json
    import pickle
    for p in c.glob("step_*.rng.pkl"):
        state = pickle.loads(p.read_bytes())
        state.pop("record")
        p.write_bytes(pickle.dumps(state))
    rec = json.loads((c / "latest.json").read_text())
    rec.pop("sha256")
    (c / "latest.json").write_text(json.dumps(rec))


def both(*fs):
    def damage(d, c):
        for f in fs:
            f(d, c)
    return damage


def refused(out, gone, d):
    return out.startswith("Cobot7ValueError: --resume") and not gone


B = [("model zip truncated to half", trunc("model"), resumed(OLD)),
     ("model zip 0 bytes", trunc("model", 0), resumed(OLD)),
     ("model zip, one bit flipped", flip("model"), resumed(OLD)),
     ("replay buffer truncated by 1 byte", trunc("replay_buffer", 0.99999), resumed(OLD)),
     ("rng.pkl deleted", lambda d, c: runs.checkpoint_files(d, NEW)["rng"].unlink(), resumed(OLD)),
     ("rng.pkl (its record) truncated", trunc("rng"), resumed(OLD)),
     ("latest.json missing, model bit flipped (rng.pkl's sha256 decides)", both(latest(None), flip("model")),
      resumed(OLD)),
     ("another valid zip in its place", lambda d, c: shutil.copy(runs.checkpoint_files(d, OLD)["model"],
                                                                 runs.checkpoint_files(d, NEW)["model"]), resumed(OLD)),
     ("both checkpoints truncated", both(trunc("model"), trunc("model", steps=OLD)), refused),
     ("old run (no records), intact", legacy, resumed(NEW)),
     ("old run, newest replay buffer truncated", both(legacy, trunc("replay_buffer")), resumed(OLD)),
     ("old run, latest.json missing too", both(legacy, latest(None)), resumed(NEW))]
for name, damage, expect in B:
    case("checkpoint", name, damage, expect)


def stray(rel, kind="file"):
    def damage(d, c):
        p = d / rel
        p.parent.mkdir(exist_ok=True)
        if kind == "dir":
            p.mkdir()
        elif kind == "link":
            (d / "user.txt").write_text("mine")
            p.symlink_to(d / "user.txt")
        else:
            p.write_text("x")
    return damage


def kept(rel):
    return lambda out, gone, d: out.startswith(f"resumed from {NEW},") and not gone and (d / rel).exists()


def removed(rel):
    return lambda out, gone, d: out.startswith(f"resumed from {NEW},") and gone == [rel]


C = [(".notes.tmp.txt", "file", kept), (".meta.json.tmp.json", "file", kept), ("notes.tmp", "file", kept),
     ("checkpoints/.x.tmp", "file", kept), (".a.b.ab.tmp", "file", kept), ("checkpoints/step_x.zip", "file", kept),
     (".meta.json.0a1b2c3d.tmp.txt", "file", kept), (".meta.json.0a1b2c3d.tmp.json", "dir", kept),
     (".model.zip.0a1b2c3d.tmp.zip", "link", kept),
     (".meta.json.0a1b2c3d.tmp.json", "file", removed), ("checkpoints/.step_400.zip.deadbeef.tmp.zip", "file", removed),
     ("monitor/.0.monitor.csv.12ab34cd.tmp.csv", "file", removed), (".write-test.k2_x9a.tmp", "file", removed)]
for rel, kind, expect in C:
    case("stray file", f"{rel} ({kind}, {'ours' if expect is removed else 'a user one'})", stray(rel, kind),
         expect(rel))


def cut_short(d, c):  # a kill while writing step_500: its model and replay buffer, no rng.pkl, no record
    for kind in ("model", "replay_buffer"):
        shutil.copy(runs.checkpoint_files(d, NEW)[kind], runs.checkpoint_files(d, 500)[kind])


case("stray file", "checkpoint step_500 cut short (model + replay, no rng, no record)", cut_short,
     lambda out, gone, d: out.startswith(f"resumed from {NEW},") and gone == ["checkpoints/step_500.replay.pkl",
                                                                            "checkpoints/step_500.zip"])

# --- bench: broken or mismatched runs ---------------------------------------------------------------
good = ROOT / "bench_src"
train("sac", REACH, control="task", steps=300, seed=0, out=good, progress_bar=False, hyperparams=HP,
      env_kwargs={"max_episode_steps": 20}, checkpoint_freq=100, log=lambda *_: None)
rb = ROOT / "bench_runs"


def brun(name, damage):
    d = rb / name
    shutil.copytree(good, d, ignore=shutil.ignore_patterns("checkpoints", "monitor", "*.png"))
    damage(d)


def edit(file, old, new):
    def damage(d):
        (d / file).write_text((d / file).read_text().replace(old, new))
    return damage


E = {"good": lambda d: None,
     "meta.json truncated": lambda d: (d / "meta.json").write_text((d / "meta.json").read_text()[:30]),
     "meta.json a JSON list": lambda d: (d / "meta.json").write_text("[]"),
     "meta.json binary": lambda d: (d / "meta.json").write_bytes(b"\xff\x00"),
     "config says torque, model is task": edit("config.yaml", "control: task", "control: torque"),
     "config says residual, model is task": edit("config.yaml", "control: task", "control: residual"),
     "config says TrackLine, model is Reach": edit("config.yaml", REACH, LINE),
     "config says td3, model is sac": edit("config.yaml", "algo: sac", "algo: td3"),
     "model.zip truncated": lambda d: (d / "model.zip").write_bytes((d / "model.zip").read_bytes()[:500]),
     "model.zip empty": lambda d: (d / "model.zip").write_bytes(b""),
     "vecnormalize.pkl garbage": lambda d: (d / "vecnormalize.pkl").write_bytes(b"garbage")}
for name, damage in E.items():
    brun(name.replace(" ", "_").replace(",", "").replace(".", ""), damage)
log = []
rows_b = bench.run_bench(runs_dir=rb, out=ROOT / "bench_out", episodes=1, seed=5, max_episode_steps=5,
                         plants=("nominal",), log=log.append)
benched = {r["policy"] for r in rows_b}
for name in E:
    key = name.replace(" ", "_").replace(",", "").replace(".", "")
    lines = [ln for ln in log if ln.startswith(f"skipped {rb / key}:")]
    outcome = "benched" if key in benched else (lines[0].replace(str(rb) + "/", "") if lines else "??")
    ok = (key in benched) == (name == "good") and len(lines) == (0 if name == "good" else 1)
    rows.append(("bench run", name, outcome[:230].replace("|", "/"), "yes" if ok else "**NO**"))
rows.append(("bench run", "(the table)", f"bench.md written with {sorted(benched)}",
             "yes" if (ROOT / "bench_out" / "bench.md").is_file() else "**NO**"))

print("| class | case | outcome | as expected |\n|---|---|---|---|")
for r in rows:
    print("| " + " | ".join(r) + " |")
shutil.rmtree(ROOT, ignore_errors=True)
