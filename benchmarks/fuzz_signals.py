"""A hostile user's run over issue 23 item 4 (SIGTERM is a Ctrl-C): SIGTERM and SIGINT at different
moments to real ``cobot7 train`` and ``cobot7 sweep`` processes (to the process, to its process
group, to a sweep and its workers as ``systemctl stop`` does).

    python benchmarks/fuzz_signals.py > FUZZ.md     (about 10 min; needs the rl extra)

Each case is judged: the exit status (128 + the first signal), no traceback, and for a sweep a
manifest whose steps are the checkpoints on disk with no worker left holding its cell's lock.
Prints a Markdown table, one row a case.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cobot7_agents import locking, runs

LINE, REACH = "cobot7/TrackLine-v0", "cobot7/Reach-v0"
TRAIN = ["train", "--algo", "sac", "--env", LINE, "--control", "residual", "--no-progress", "--seed", "2",
         "--checkpoint-freq", "100", "--env-kwargs", "max_episode_steps=20",
         "--hyperparams", "learning_starts=50", "buffer_size=5000", "batch_size=32", "policy_kwargs.net_arch=[16]"]
PPO = ["train", "--algo", "ppo", "--env", LINE, "--control", "residual", "--no-progress", "--checkpoint-freq", "128",
       "--env-kwargs", "max_episode_steps=20", "--hyperparams", "n_steps=64", "batch_size=32", "n_envs=1"]
ROOT = Path(tempfile.mkdtemp(prefix="fuzz-signals-"))
rows = []


def cobot7(*args, **popen):
    cmd = [sys.executable, "-c", "import sys; from cobot7_env.cli import main; sys.exit(main())", *args]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("COBOT7_TRACEBACK", None)
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, **popen)


def wait(pred, proc, timeout=180):
    t0 = time.time()
    while not pred():
        if proc.poll() is not None or time.time() - t0 > timeout:
            return False
        time.sleep(0.005)
    return True


def steps(d):
    ck = runs.latest_checkpoint(d)
    return ck["steps"] if ck else -1


def segs(d):
    try:
        return [(s["start_step"], s["status"]) for s in runs.read_meta(d).get("segments", [])]
    except Exception:  # noqa: BLE001
        return "?"


def last_err(err):
    lines = [ln for ln in err.splitlines() if ln.startswith("cobot7 ")]
    return lines[-1] if lines else (err.strip().splitlines() or [""])[-1]


def train_case(name, args, when, sigs, expect_rc, gap=0.0, group=False, prepare=None):
    d = ROOT / f"t{len(rows)}"
    if prepare:
        prepare(d)
    p = cobot7(*args, "--out", str(d), *(["--resume"] if prepare else []), start_new_session=group)
    reached = wait(lambda: when(d), p)
    for i, sig in enumerate(sigs):
        if i:
            time.sleep(gap)
        (os.killpg(p.pid, sig) if group else p.send_signal(sig))
    _, err = p.communicate(timeout=300)
    ck = steps(d) if d.exists() else None
    out = (f"exit {p.returncode}; {last_err(err)[:170]}; run dir {'kept' if d.exists() else 'absent'}; "
           f"checkpoint {ck}; segments {segs(d) if d.exists() else '-'}; locked {d.exists() and locking.is_locked(d)}")
    ok = reached and p.returncode in (expect_rc if isinstance(expect_rc, tuple) else (expect_rc,)) and "Traceback" not in err
    rows.append(("signal (train)", name, out.replace(str(d), "RUN").replace("|", "/"), "yes" if ok else "**NO**"))


def resumable(d):
    p = cobot7(*TRAIN, "--steps", "100000", "--out", str(d))
    wait(lambda: steps(d) >= 100, p)
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=300)


T, I = signal.SIGTERM, signal.SIGINT
has_cfg = lambda d: (d / "config.yaml").exists()  # noqa: E731
started = lambda d: (d / "meta.json").exists() and "segments" in runs.read_meta(d) and bool(runs.read_meta(d)["segments"])  # noqa: E731
ck100 = lambda d: steps(d) >= 100  # noqa: E731
train_case("SIGTERM 0.3 s after start (Python importing; no handler yet: killed, shell $? 143)", TRAIN + ["--steps", "100000"],
           lambda d: time.sleep(0.3) or True, [T], (-15, 143))
train_case("SIGTERM once config.yaml is written (model being built)", TRAIN + ["--steps", "100000"], has_cfg, [T], 143)
train_case("SIGTERM right after the segment starts", TRAIN + ["--steps", "100000"], started, [T], 143)
train_case("SIGTERM after the first checkpoint", TRAIN + ["--steps", "100000"], ck100, [T], 143)
train_case("SIGTERM twice, 0.05 s apart", TRAIN + ["--steps", "100000"], ck100, [T, T], 143, gap=0.05)
train_case("SIGINT then SIGTERM", TRAIN + ["--steps", "100000"], ck100, [I, T], 130, gap=0.05)
train_case("SIGTERM then SIGINT", TRAIN + ["--steps", "100000"], ck100, [T, I], 143, gap=0.05)
train_case("SIGTERM to the process group", TRAIN + ["--steps", "100000"], ck100, [T], 143, group=True)
train_case("SIGTERM to a resumed run", TRAIN + ["--steps", "100000"],
           lambda d: len(segs(d)) == 2 and steps(d) >= 200, [T], 143, prepare=resumable)
train_case("SIGTERM to PPO (a rollout boundary)", PPO + ["--steps", "100000"], lambda d: steps(d) >= 128, [T], 143)
train_case("SIGTERM as a checkpoint is written", TRAIN + ["--steps", "100000"],
           lambda d: any((d / "checkpoints").glob(".step_*tmp*")) if (d / "checkpoints").is_dir() else False, [T], 143)
train_case("SIGINT after the first checkpoint (unchanged)", TRAIN + ["--steps", "100000"], ck100, [I], 130)

# --- sweeps ------------------------------------------------------------------------------------------
GRID = (f"algo: td3\nseed: [0, 1]\nsteps: 1000\nenv: {REACH}\ncontrol: task\ncheckpoint_freq: 200\n"
        "env_kwargs: {max_episode_steps: 50}\nhyperparams: {learning_starts: 100, buffer_size: 2000, batch_size: 32, "
        "policy_kwargs.net_arch: [16]}\neval: {episodes: 2, max_episode_steps: 20}\n")
grid = ROOT / "grid.yaml"
grid.write_text(GRID)


def manifest(out):
    try:
        return json.loads((out / "manifest.json").read_text())
    except (OSError, ValueError):
        return None


def cells(out):
    m = manifest(out)
    return [out / "cells" / c["name"] for c in m["cells"]] if m else []


def cell_steps(d):
    return steps(d) if (d / "checkpoints").is_dir() else 0


def sweep_case(name, when, target, expect_rc):
    out = ROOT / f"s{len(rows)}"
    p = cobot7("sweep", str(grid), "--out", str(out), "--workers", "2", start_new_session=True)
    reached = wait(lambda: when(out), p)
    for who in target(p, out):
        if who == "group":
            os.killpg(p.pid, T)
        else:
            os.kill(who, T)
    _, err = p.communicate(timeout=300)
    m = manifest(out) or {"cells": []}
    disk = [cell_steps(d) for d in cells(out)]
    locked = [locking.is_locked(d) for d in cells(out)]
    match = [c["steps"] for c in m["cells"]] == disk
    out_s = (f"exit {p.returncode}; {last_err(err)[:120]}; manifest {m.get('state')}, steps {[c['steps'] for c in m['cells']]}"
             f" = disk {disk}: {match}; workers' locks held {locked}; cell segments {[segs(d) for d in cells(out)]}")
    ok = reached and p.returncode == expect_rc and match and not any(locked) and "Traceback" not in err
    rows.append(("signal (sweep)", name, out_s.replace(str(out), "DIR").replace("|", "/"), "yes" if ok else "**NO**"))


both_ck = lambda out: len(cells(out)) == 2 and all(cell_steps(d) >= 200 for d in cells(out))  # noqa: E731
pids = lambda out: [c["pid"] for c in manifest(out)["cells"] if c.get("pid")]  # noqa: E731
sweep_case("SIGTERM to the sweep's process group", both_ck, lambda p, out: ["group"], 143)
sweep_case("SIGTERM to the sweep process", both_ck, lambda p, out: [p.pid], 143)
sweep_case("SIGTERM to the sweep and each worker (systemd's cgroup)", both_ck,
           lambda p, out: [p.pid, *pids(out)], 143)
sweep_case("SIGTERM to the group before any checkpoint", lambda out: len(cells(out)) == 2 and all(
    (d / "meta.json").exists() for d in cells(out)), lambda p, out: ["group"], 143)

print("| class | case | outcome | as expected |\n|---|---|---|---|")
for r in rows:
    print("| " + " | ".join(r) + " |")
