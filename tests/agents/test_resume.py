"""Training that survives Ctrl-C and kill -9: a resumed run equals the uninterrupted one bit for bit
(SAC, TD3 + HER), Ctrl-C saves a checkpoint and exits 130 with one line, kill -9 leaves nothing
that blocks the next start, and a second process on the same run is refused by the lock."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.slow  # every test trains (and test_ctrl_c_... sends signals)
pytest.importorskip("stable_baselines3")

from cobot7_agents import curves, locking, runs  # noqa: E402
from cobot7_agents.train import TrainingInterrupted  # noqa: E402

from .common import LINE, train_tiny  # noqa: E402


def _callback(at: int, action):
    from stable_baselines3.common.callbacks import BaseCallback

    class At(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == at:
                action()
            return True

    return At()


class _Crash(Exception):
    pass


def _raise():
    raise _Crash


def _returns(run_dir) -> list[str]:
    """The episode returns of the monitor files, as written (6 decimals), in order."""
    return [line.split(",")[0] for f in curves.monitor_files(run_dir) for line in f.read_text().splitlines()[2:]]


def _params(run_dir, algo):
    from cobot7_agents.loading import load_model

    return load_model(run_dir / "model.zip", algo, inference=True).policy.state_dict()


@pytest.mark.parametrize("algo, stop", [("sac", "ctrl-c"), ("td3", "crash"), ("td3", "stop"), ("crossq", "crash")])
def test_resumed_run_equals_the_uninterrupted_one(trained, tmp_path, algo, stop):
    """The fixture's run is the uninterrupted one; this one stops at step 700 (SAC: a Ctrl-C, which
    finishes the episode and saves there; TD3 + HER: an error, so the resume starts from the
    periodic checkpoint on the first episode boundary after 512; or ``TrainOptions.stop`` set, a
    Ray task's Ctrl-C, as the Ctrl-C) and resumes to the same total."""
    import threading

    import torch

    _, dirs = trained
    out = tmp_path / f"{algo}_{stop}"
    if stop in ("ctrl-c", "stop"):
        event = threading.Event()
        action = event.set if stop == "stop" else (lambda: os.kill(os.getpid(), signal.SIGINT))
        with pytest.raises(TrainingInterrupted) as stopped:
            train_tiny(algo, out, callbacks=[_callback(700, action)], stop=event)
        ck = stopped.value.checkpoint
        assert ck["steps"] >= 700 and ck["exact"] and ck["steps"] % 50 == 0  # an episode boundary (50-step episodes)
        assert str(stopped.value).startswith(f"interrupted; checkpoint at {ck['steps']} steps: {ck['model']}; "
                                             f"continue with: cobot7 train --algo {algo} ")
        assert str(stopped.value).endswith(f"--out {out} --resume")
    else:
        with pytest.raises(_Crash):
            train_tiny(algo, out, callbacks=[_callback(700, _raise)])
        ck = runs.latest_checkpoint(out)
        assert 512 <= ck["steps"] < 700 and ck["exact"]
    train_tiny(algo, out, resume=True)
    assert _returns(out) == _returns(dirs[algo]) and len(_returns(out)) >= 15
    a, b = _params(out, algo), _params(dirs[algo], algo)
    assert all(torch.equal(a[k], b[k]) for k in a)
    segments = runs.read_meta(out)["segments"]
    assert [(s["start_step"], s["status"]) for s in segments] == [
        (0, "failed" if stop == "crash" else "interrupted"), (ck["steps"], "finished")]


# --- separate processes: Ctrl-C, kill -9, the lock -------------------------------------------------
TRAIN = ["train", "--algo", "sac", "--env", LINE, "--control", "residual", "--no-progress", "--seed", "2",
         "--checkpoint-freq", "100", "--env-kwargs", "max_episode_steps=20",
         "--hyperparams", "learning_starts=50", "buffer_size=5000", "batch_size=32", "policy_kwargs.net_arch=[16]"]


def _cobot7(*args, **popen):
    cmd = [sys.executable, "-c", "import sys; from cobot7_env.cli import main; sys.exit(main())", *args]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("COBOT7_TRACEBACK", None)
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, **popen)


def _wait_for(predicate, proc, timeout=120.0):
    t0 = time.time()
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"exited {proc.returncode} early: {proc.communicate()}")
        if time.time() - t0 > timeout:
            proc.kill()
            raise AssertionError("timed out")
        time.sleep(0.1)


def _steps(run_dir) -> int:
    ck = runs.latest_checkpoint(run_dir)
    return ck["steps"] if ck else -1


def _stop_between_checkpoints(proc, run_dir, after: int) -> None:
    """SIGSTOP ``proc`` once it has a checkpoint beyond ``after`` and at a moment when meta.json
    records it (a checkpoint's files land before its meta.json update: a kill in between, likely
    on a loaded machine, would leave the segment's end_step one checkpoint behind)."""
    while True:
        _wait_for(lambda: _steps(run_dir) > after, proc)
        proc.send_signal(signal.SIGSTOP)
        if runs.read_meta(run_dir)["segments"][-1]["end_step"] == _steps(run_dir):
            return
        proc.send_signal(signal.SIGCONT)
        time.sleep(0.05)


def test_ctrl_c_kill_9_and_the_lock_in_real_processes(tmp_path):
    out = tmp_path / "run"
    first = _cobot7(*TRAIN, "--steps", "100000", "--out", str(out))
    _wait_for(lambda: _steps(out) > 0, first)
    assert locking.is_locked(out)
    # a second process on the same run directory is refused while the first trains
    second = _cobot7(*TRAIN, "--steps", "100000", "--out", str(out), "--resume")
    _, err = second.communicate(timeout=120)
    assert second.returncode == 2, err
    assert err == (f"cobot7 train: error: --out {out}: is being trained by another process (pid {first.pid}); "
                   "wait for it to end or stop it (Ctrl-C) first\n")
    # Ctrl-C: the episode is finished, a checkpoint saved, one line naming it and --resume, exit 130
    first.send_signal(signal.SIGINT)
    stdout, err = first.communicate(timeout=120)
    assert first.returncode == 130, err
    ck = runs.latest_checkpoint(out)
    assert err.splitlines()[-1] == (f"cobot7 train: interrupted; checkpoint at {ck['steps']} steps: {ck['model']}; "
                                    f"continue with: cobot7 train --algo sac --env {LINE} --out {out} --resume")
    assert "Traceback" not in err and err.count("cobot7 train:") == 1 and ck["model"].is_file() and ck["exact"]
    assert not locking.is_locked(out)
    interrupted_at = ck["steps"]
    assert runs.read_meta(out)["segments"][0]["status"] == "interrupted"
    # --resume continues from that checkpoint; kill -9 it after its first checkpoint of its own
    third = _cobot7(*TRAIN, "--steps", "100000", "--out", str(out), "--resume")
    _stop_between_checkpoints(third, out, after=interrupted_at)
    third.send_signal(signal.SIGKILL)
    stdout, _ = third.communicate(timeout=60)
    assert f"resuming {out} from checkpoint at {interrupted_at} steps" in stdout
    killed_at = _steps(out)
    # what a process killed in the middle of a checkpoint leaves: temporary files, an unfinished checkpoint
    leftovers = [out / "checkpoints" / f".step_{killed_at + 100}.zip.x1.tmp.zip", out / ".meta.json.x2.tmp.json",
                 out / "checkpoints" / f"step_{killed_at + 100}.zip"]
    for p in leftovers:
        p.write_bytes(b"partial")
    assert not locking.is_locked(out)  # the lock died with the process
    fourth = _cobot7(*TRAIN, "--out", str(out), "--resume", "--steps", str(killed_at + 40))
    stdout, err = fourth.communicate(timeout=120)
    assert fourth.returncode == 0, err
    assert f"resuming {out} from checkpoint at {killed_at} steps" in stdout
    assert not any(p.exists() for p in leftovers)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["finished"] and meta["steps"] == killed_at + 40
    assert [(s["start_step"], s["status"]) for s in meta["segments"]] == [
        (0, "interrupted"), (interrupted_at, "killed"), (killed_at, "finished")]
    assert meta["segments"][1]["end_step"] == killed_at  # updated as its checkpoints landed


def test_sigterm_checkpoints_and_a_resume_skips_a_damaged_newest_checkpoint(tmp_path):
    """SIGTERM is a Ctrl-C (a checkpoint at the episode's end, segment ``terminated``, exit 143);
    the resume, with latest.json gone and that checkpoint truncated, starts from the one before,
    says so in one line and leaves the user's files."""
    out = tmp_path / "run"
    first = _cobot7(*TRAIN, "--steps", "100000", "--out", str(out))
    _wait_for(lambda: _steps(out) >= 200, first)
    first.send_signal(signal.SIGTERM)
    _, err = first.communicate(timeout=120)
    assert first.returncode == 143, err
    ck = runs.latest_checkpoint(out)
    assert err.splitlines()[-1].startswith(f"cobot7 train: terminated; checkpoint at {ck['steps']} steps: ")
    assert "Traceback" not in err and ck["exact"] and runs.read_meta(out)["segments"][0]["status"] == "terminated"
    older = max(s for s in runs.checkpoint_steps(out) if s < ck["steps"])
    (out / "checkpoints" / "latest.json").unlink()
    data = ck["model"].read_bytes()
    ck["model"].write_bytes(data[: len(data) - 100])
    users = [out / ".notes.tmp.txt", out / "checkpoints" / ".keep.tmp"]
    for p in users:
        p.write_text("mine")
    second = _cobot7(*TRAIN, "--out", str(out), "--resume", "--steps", str(older + 40))
    stdout, err = second.communicate(timeout=120)
    assert second.returncode == 0, err
    assert [line for line in err.splitlines() if "resum" in line] == [  # (pybullet prints its build time there)
        f"--resume {out}: resuming from step_{older} (sha256 verified); skipped step_{ck['steps']} "
        f"(step_{ck['steps']}.zip: sha256 differs from its record (corrupt or truncated)); latest.json missing; "
        "rewritten"]
    assert f"resuming {out} from checkpoint at {older} steps" in stdout
    assert all(p.read_text() == "mine" for p in users)
    meta = runs.read_meta(out)
    assert meta["finished"] and meta["steps"] == older + 40
    assert [(s["start_step"], s["status"]) for s in meta["segments"]] == [(0, "terminated"), (older, "finished")]
