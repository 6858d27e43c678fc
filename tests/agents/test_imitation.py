"""cobot7_agents.imitation: behaviour cloning on a recording and on DART-noised expert episodes,
the clone as an SB3 policy and as the start of a SAC run (--init-actor)."""
from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from cobot7_env.errors import Cobot7ValueError  # noqa: E402

from cobot7_agents import bench, imitation, runs  # noqa: E402
from cobot7_agents.train import train  # noqa: E402

from .common import LINE, REACH  # noqa: E402


@pytest.mark.slow  # trains
def test_bc_trains_on_a_recording_and_loads_as_sb3_policy(tmp_path):
    from stable_baselines3 import SAC
    from stable_baselines3.sac.policies import MultiInputPolicy

    from cobot7_env.envs.expert import record_expert_episodes

    npz = tmp_path / "expert.npz"
    record_expert_episodes(REACH, npz, n_episodes=2, seed=0, control="task", max_episode_steps=30)
    log = []
    out = imitation.train_bc(REACH, control="task", out=tmp_path / "bc", data=npz, epochs=20,
                             hyperparams={"policy_kwargs": {"net_arch": [32, 32]}}, log=log.append)
    loss = [float(line.split(",")[1]) for line in (out / "bc_loss.csv").read_text().splitlines()[1:]]
    assert len(loss) == 20 and loss[-1] < loss[0]
    model, vecnorm = imitation.load_policy(out)
    assert isinstance(model, SAC) and vecnorm is not None
    policy = MultiInputPolicy.load(str(out / "policy.zip"), device="cpu")
    data = imitation.load_npz(npz)
    obs = vecnorm.normalize_obs({k: v[:5] for k, v in data["observations"].items()})
    a_model, _ = model.predict(obs, deterministic=True)
    a_policy, _ = policy.predict(obs, deterministic=True)
    assert a_model.shape == (5, 6) and np.allclose(a_model, a_policy)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["algo"] == "bc" and meta["steps"] == 60
    run = {"dir": out, "name": out.name, "cfg": runs.read_yaml(out / "config.yaml"), "meta": meta}
    m = bench.evaluate(REACH, {"control": "task"}, lambda env: bench.load_agent(run), 1, 0, max_episode_steps=10)
    assert m["episodes"] == 1
    assert log[0] == f"loaded 60 expert steps from {npz}" and log[-1].startswith("done: BC on 60 expert steps")
    with pytest.raises(FileExistsError) as taken:  # a model is never overwritten
        imitation.train_bc(REACH, control="task", out=out, data=npz, epochs=1, log=log.append)
    assert taken.value.filename == str(out) and str(taken.value).startswith(f"--out {out}: already holds a model")


@pytest.mark.slow  # trains
def test_bc_dart_recording_and_sac_warm_start(tmp_path):
    import torch
    from stable_baselines3 import SAC

    bc = imitation.train_bc(LINE, control="task", out=tmp_path / "bc", episodes=2, epochs=2,
                            env_kwargs={"max_episode_steps": 20}, log=lambda *_: None)
    data = np.load(bc / "expert_data.npz")
    assert data["actions"].shape == (40, 6) and data["noise_std"].tolist() == [0.0, 0.1]
    # learning_starts > steps: no gradient step, so the saved actor is the clone's
    sac = train("sac", LINE, control="task", steps=30, seed=0, out=tmp_path / "sac", progress_bar=False,
                hyperparams={"learning_starts": 1000, "buffer_size": 100},
                env_kwargs={"max_episode_steps": 20}, init_actor=bc / "model.zip", log=lambda *_: None)
    a = SAC.load(str(bc / "model.zip"), device="cpu").actor.state_dict()
    b = SAC.load(str(sac / "model.zip"), device="cpu").actor.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)

    def train_small(out):  # an actor of another net_arch than the clone's
        train("sac", LINE, control="task", steps=30, seed=0, out=out, progress_bar=False,
              hyperparams={"learning_starts": 1000, "buffer_size": 100, "policy_kwargs": {"net_arch": [8]}},
              env_kwargs={"max_episode_steps": 20}, init_actor=bc / "model.zip", log=lambda *_: None)

    with pytest.raises(ValueError, match="does not fit this run's policy"):
        train_small(tmp_path / "sac_small")
    assert not (tmp_path / "sac_small").exists()  # the run that never started left nothing behind
    mine = tmp_path / "mine"  # a directory the user made: only the run's own files go
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(Cobot7ValueError, match=r"--init-actor .*net_arch \[256, 256\] vs \[8\]"):
        train_small(mine)
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


def test_bc_bad_input_is_a_user_error(tmp_path):
    bad = tmp_path / "bad.npz"
    np.savez(bad, observations=np.zeros((3, 2), np.float32))
    with pytest.raises(Cobot7ValueError, match=f"--data {bad}: expected an expert recording .*missing actions, episode_starts"):
        imitation.load_npz(bad)
    with pytest.raises(Cobot7ValueError, match="'epoch': not a bc config key"):
        imitation.train_bc(LINE, out=tmp_path / "bc", hyperparams={"epoch": 3})
    with pytest.raises(Cobot7ValueError, match="^env_wrapper 'gymnasium.wrappers.FlattenObservation': cobot7 bc clones"):
        imitation.train_bc(LINE, out=tmp_path / "bc", hyperparams={"env_wrapper": "gymnasium.wrappers.FlattenObservation"})
    with pytest.raises(Cobot7ValueError, match="^policy MlpPolicy: cobot7/Reach-v0's observation is a Dict"):
        imitation.train_bc("cobot7/Reach-v0", control="task", out=tmp_path / "bc", hyperparams={"policy": "MlpPolicy"})
    with pytest.raises(FileNotFoundError) as missing:
        imitation.train_bc(LINE, out=tmp_path / "bc", data=tmp_path / "none.npz")
    assert missing.value.filename == str(tmp_path / "none.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.npz"]
