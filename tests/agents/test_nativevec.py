"""``cobot7 train --vec native``: the SB3 adapter on the native vector env trains the same bits as
SB3's DummyVecEnv (the default): the same monitor files and final parameters, from a fresh start
and resumed from a checkpoint (on either vec), on the ideal plant with two envs; ``--vec-threads``
recorded in config.yaml and kept by a resume; bad values refused naming them."""
from __future__ import annotations

import threading

import pytest

pytest.importorskip("stable_baselines3")

from cobot7_agents import runs  # noqa: E402
from cobot7_agents.train import TrainingInterrupted, train  # noqa: E402
from cobot7_env.errors import Cobot7ValueError  # noqa: E402

from .common import LINE  # noqa: E402

#: PPO on two ideal-plant envs, 32-step episodes: 4 rollouts of 2 x 64 steps, episode ends inside.
HP = {"n_steps": 64, "n_envs": 2, "batch_size": 64, "n_epochs": 1, "policy_kwargs": {"net_arch": [16]}}
STEPS = 512


def _train(out, vec, **kwargs):
    return train("ppo", LINE, control="residual", steps=STEPS, seed=3, out=out, progress_bar=False,
                 hyperparams=HP, env_kwargs={"max_episode_steps": 32, "plant": "ideal"},
                 checkpoint_freq=256, log=lambda *_: None, vec=vec, **kwargs)


def _monitors(run_dir) -> list[str]:
    """Every monitor file's rows (return, length, time stripped), rank by rank."""
    from cobot7_agents import curves

    return [",".join(line.split(",")[:2]) for f in curves.monitor_files(run_dir)
            for line in f.read_text().splitlines()[2:]]


def _params(run_dir):
    from cobot7_agents.loading import load_model

    return load_model(run_dir / "model.zip", "ppo", inference=True).policy.state_dict()


def _equal(a, b) -> bool:
    import torch

    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def _stop_at(at: int, event: threading.Event):
    from stable_baselines3.common.callbacks import BaseCallback

    class At(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == at:
                event.set()  # TrainOptions.stop: the run stops as on Ctrl-C, a checkpoint first
            return True

    return At()


@pytest.mark.slow  # four tiny PPO runs (~12 s)
def test_native_vec_trains_and_resumes_as_dummy_to_the_bit(tmp_path):
    dummy = _train(tmp_path / "dummy", "dummy")
    native = _train(tmp_path / "native", "native")
    rows = _monitors(dummy)
    assert len(rows) >= 14 and len(set(rows)) > 10  # episodes ended in both ranks, with returns that differ
    assert _monitors(native) == rows
    assert _equal(_params(native), _params(dummy))
    # stopped on native after 300 steps, resumed once on native and once on dummy: the same run
    for second in ("native", "dummy"):
        out, event = tmp_path / f"resumed_{second}", threading.Event()
        with pytest.raises(TrainingInterrupted):
            _train(out, "native", callbacks=[_stop_at(300, event)], stop=event)
        assert 0 < runs.latest_checkpoint(out)["steps"] < STEPS
        _train(out, second, resume=True)
        assert _monitors(out) == rows
        assert _equal(_params(out), _params(dummy))


def test_a_bad_vec_is_refused_naming_it(tmp_path, capsys, monkeypatch):
    from cobot7_env.cli import main

    with pytest.raises(Cobot7ValueError, match=r"--vec: expected one of \('dummy', 'native'\), got 'numpy'"):
        _train(tmp_path / "bad", "numpy")
    assert not (tmp_path / "bad").exists()
    # the CLI: one error line, exit 2, nothing written
    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--algo", "ppo", "--env", LINE, "--vec", "numpy", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err == "cobot7 train: error: --vec: expected one of ('dummy', 'native'), got 'numpy'\n"
    assert list(tmp_path.iterdir()) == []


def test_native_vec_across_engines_is_refused_unless_every_engine_is_ideal(tmp_path, capsys, monkeypatch):
    """The native env steps only ideal-plant arms in its C call: --engines with another plant is one
    error line, nothing written, and a resumed run's engines (its config's) are refused before a
    monitor file is cut back."""
    pytest.importorskip("pybullet")
    from cobot7_agents.vecenv import build_vec_env, check_vec
    from cobot7_env.cli import main

    assert check_vec("native", ("ideal",)) == "native" and check_vec("dummy", ("ideal", "pybullet")) == "dummy"
    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    monkeypatch.chdir(tmp_path)
    argv = ["train", "--algo", "ppo", "--env", LINE, "--vec", "native", "--engines", "ideal", "pybullet"]
    assert main([*argv, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "cobot7 train: error: --vec native: expected every engine to be ideal (its physics in one C call), "
        "got --engines ideal pybullet; use --vec dummy\n"
    )
    assert list(tmp_path.iterdir()) == []
    # a resume: the config's engines, the monitor file as it was
    monitor = tmp_path / "run" / runs.MONITOR_DIR / "0.monitor.csv"
    monitor.parent.mkdir(parents=True)
    monitor.write_text("#{}\nr,l,t\n1.0,32,0.1\n2.0,32,0.2\n")
    cfg = {"n_envs": 2, "engines": ["pybullet", "ideal"], "env_id": LINE, "env_kwargs": {}, "seed": 0}
    with pytest.raises(Cobot7ValueError, match=r"--vec native: .*got --engines pybullet ideal"):
        build_vec_env(cfg, tmp_path / "run", resume_steps=32, vec="native")
    assert monitor.read_text() == "#{}\nr,l,t\n1.0,32,0.1\n2.0,32,0.2\n"


def test_vec_threads_is_recorded_and_a_resume_keeps_it(tmp_path, monkeypatch):
    """--vec-threads goes into config.yaml with --vec native; a resume without either keeps both (the
    native env on the run's threads), one with --vec dummy drops them; a dummy run's config has neither."""
    from cobot7_agents import nativevec

    seen: list[int] = []
    real = nativevec.NativeVecEnv.__init__

    def spy(self, env_fns, num_threads=None):
        real(self, env_fns, num_threads)
        seen.append(self.num_threads)

    monkeypatch.setattr(nativevec.NativeVecEnv, "__init__", spy)
    out, event = tmp_path / "run", threading.Event()
    with pytest.raises(TrainingInterrupted):
        _train(out, "native", vec_threads=2, callbacks=[_stop_at(128, event)], stop=event)
    cfg = runs.read_yaml(out / runs.CONFIG)
    assert (cfg["vec"], cfg["vec_threads"], seen) == ("native", 2, [2])
    _train(out, None, resume=True)
    assert seen == [2, 2] and runs.read_yaml(out / runs.CONFIG)["vec_threads"] == 2
    # the default, 1; a dummy run's config as before; --vec dummy on a native run's resume drops both
    from cobot7_agents.vecenv import apply_vec

    for vec, before, after in (("native", {}, {"vec": "native", "vec_threads": 1}), ("dummy", {}, {}),
                               (None, {"vec": "native", "vec_threads": 2}, {"vec": "native", "vec_threads": 2}),
                               ("dummy", {"vec": "native", "vec_threads": 2}, {})):
        apply_vec(before, vec, None)
        assert before == after


def test_a_bad_vec_threads_is_refused_naming_it(tmp_path, capsys, monkeypatch):
    from cobot7_env.cli import main

    with pytest.raises(Cobot7ValueError, match=r"--vec-threads: expected an int in \[1, 256\], got 0"):
        _train(tmp_path / "bad", "native", vec_threads=0)
    with pytest.raises(Cobot7ValueError, match=r"--vec-threads 2: expected --vec native .*got --vec dummy"):
        _train(tmp_path / "bad", "dummy", vec_threads=2)
    assert not (tmp_path / "bad").exists()
    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    monkeypatch.chdir(tmp_path)
    argv = ["train", "--algo", "ppo", "--env", LINE, "--no-progress", "--vec-threads"]
    for value, line in (("x", "expected an int in [1, 256], got 'x'"), ("257", "expected an int in [1, 256], got '257'"),
                        ("2", "2: expected --vec native (DummyVecEnv steps its envs one by one), got --vec dummy")):
        assert main([*argv, value]) == 2
        assert capsys.readouterr().err == f"cobot7 train: error: --vec-threads{'' if value == '2' else ':'} {line}\n"
    assert list(tmp_path.iterdir()) == []
