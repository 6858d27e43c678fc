"""cobot7_agents.datasets and `cobot7 dataset` (issue 28, item 1): Minari datasets of the expert's
and a run's episodes; their replay on the recovered env, bit for bit; the ticks; the metadata; the
recipe; the bad input; `cobot7 bc --dataset`."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

pytest.importorskip("minari")
pytest.importorskip("stable_baselines3")

from cobot7_env.envs import ENV_IDS  # noqa: E402
from cobot7_env.errors import Cobot7ValueError  # noqa: E402

from cobot7_agents import datasets  # noqa: E402

SHORT = {"max_episode_steps": 4}


@pytest.fixture(autouse=True)
def _store(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    return tmp_path / "minari"


def _make(env_id, control, plant="ideal", **kw):
    kw.setdefault("episodes", 2)
    kw.setdefault("ref_episodes", 1)
    extra = {**SHORT, "plant": plant, **kw.pop("extra", {})}
    return datasets.create(env_id, control=control, extra_env_kwargs=extra, log=lambda *_: None, **kw)


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return np.array_equal(np.asarray(a), np.asarray(b))


def _plants():
    out = ["ideal", "pybullet"]
    try:
        import mujoco  # noqa: F401

        out.append(pytest.param("mujoco", marks=pytest.mark.slow))  # the fast lane: two plants suffice
    except ImportError:
        pass
    return [*out, pytest.param("fmu", marks=pytest.mark.slow)]  # its FMU is built once, cached


@pytest.mark.parametrize("plant", _plants())
@pytest.mark.parametrize("control", ["torque", "residual", "task"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_replay_on_the_recovered_env_is_bit_for_bit(env_id, control, plant, request):
    if plant == "fmu":
        request.getfixturevalue("c_compiler")  # skips where there is none
    ds = _make(env_id, control, plant, seed=3)
    assert ds.total_episodes == 2 and ds.total_steps == 8
    assert [m["seed"] for m in ds.storage.get_episode_metadata([0, 1])] == [3, 4]
    for i, ep in enumerate(ds.iterate_episodes()):
        obs, rewards = datasets.replay(ds, i)
        assert _same(obs, ep.observations) and np.array_equal(rewards, ep.rewards)
    assert ds.recover_environment().spec.kwargs["plant"] == plant


def test_ticks_are_the_plants_state_and_torque_at_1_khz():
    import gymnasium as gym

    ds = _make("cobot7/TrackLine-v0", "torque", episodes=1)
    ep = next(iter(ds.iterate_episodes()))
    ticks = ep.infos["ticks"]
    assert ticks["q"].shape == (5, 10, 7) and np.isnan(ticks["q"][0]).all()  # reset: no tick ran
    env = gym.make(ds.env_spec)
    env.reset(seed=0)
    robot = env.unwrapped.robot
    tau_max = robot.model.tau_max
    for t, action in enumerate(ep.actions):
        env.step(action)
        q, qd = ticks["q"][t + 1], ticks["qd"][t + 1]
        # the torque mode holds action * tau_max over the step; the last tick is the step's state
        assert np.array_equal(ticks["tau"][t + 1], np.tile(np.clip(action, -1, 1) * tau_max, (10, 1)))
        assert np.array_equal(q[-1], robot.q) and np.array_equal(qd[-1], robot.qd)
        # 1 ms apart: each tick's change of q is dt times its mean velocity (trapezoid rule)
        assert np.allclose(np.diff(q, axis=0), 1e-3 * (qd[1:] + qd[:-1]) / 2, rtol=0, atol=1e-7)
    env.close()
    assert set(ep.infos) >= {"position_error_m", "reward_position", "ticks"} and "termination_reason" not in ep.infos
    # the ideal plant's residual mode runs a whole step in C (step_mode): recorded, it goes tick by tick
    ticks = next(iter(_make("cobot7/TrackLine-v0", "residual", episodes=1).iterate_episodes())).infos["ticks"]
    assert not any(np.isnan(ticks[k][1:]).any() for k in ("q", "qd", "tau"))


def test_metadata_env_specs_and_reference_scores():
    import gymnasium as gym

    ds = _make("cobot7/TrackLine-v0", "residual", plant="pybullet", mismatch=True, ref_episodes=2)
    meta = ds.storage.metadata
    assert ds.spec.dataset_id == "cobot7/trackline-residual-expert-mismatch-v0"
    for spec in (ds.env_spec, gym.envs.registration.EnvSpec.from_json(meta["eval_env_spec"])):
        assert spec.id == "cobot7/TrackLine-v0"
        assert spec.kwargs["payload_mass"] == 2.0 and spec.kwargs["joint_friction"] == 1.0
        assert json.loads(spec.to_json())["kwargs"] == spec.kwargs
    assert meta["ref_min_score"] < meta["ref_max_score"]  # the random policy scores below the expert
    env = gym.make(ds.env_spec)
    ref = datasets.mean_return(env, datasets._random(env, 0), 2, datasets.REF_SEED)
    env.close()
    assert ref == pytest.approx(meta["ref_min_score"])
    assert meta["algorithm_name"].startswith("cobot7 expert")
    assert meta["cobot7"]["mismatch"] is True and meta["cobot7"]["control"] == "residual"
    from cobot7_env import __version__

    assert meta["cobot7"]["version"] == __version__
    assert f"cobot7-env=={__version__}" in meta["requirements"] and any(
        r.startswith("pybullet==") for r in meta["requirements"]
    )


def test_json_env_kwargs_randomize_and_a_model_path():
    from cobot7_env.model.params import DATA_FILE as DEFAULT_MODEL_PATH

    randomize = {"payload_mass": (0.0, 1.0)}
    ds = _make("cobot7/Reach-v0", "task", extra={"randomize": randomize, "model": str(DEFAULT_MODEL_PATH)})
    spec = ds.recover_environment().spec
    assert spec.kwargs["randomize"] == {"payload_mass": [0.0, 1.0]} and spec.kwargs["model"] == str(DEFAULT_MODEL_PATH)
    obs, rewards = datasets.replay(ds, 1)
    assert _same(obs, next(iter(ds.iterate_episodes([1]))).observations)
    import gymnasium as gym

    from cobot7_env.errors import Cobot7TypeError

    with pytest.raises(Cobot7TypeError, match=r"model: expected .* a model file's path \(no such file\), got 'no.toml'"):
        gym.make("cobot7/Reach-v0", model="no.toml")
    from cobot7_env.model.params import Model

    with pytest.raises(Cobot7ValueError, match=r"^env kwarg model=Model\(.*: not JSON-able"):
        _make("cobot7/Reach-v0", "task", extra={"model": Model.default()})


def _cli(*argv):
    from cobot7_env.cli.app import main

    return main(["dataset", *argv])


def test_cli_create_list_show_delete_and_bad_input(capsys, _store, tmp_path, monkeypatch):
    line = "cobot7/TrackLine-v0"
    assert _cli("create", "--env", line, "--episodes", "1", "--ref-episodes", "1", "--id", "me/line-v2") == 0
    capsys.readouterr()
    assert _cli("list") == 0 and "me/line-v2  cobot7/TrackLine-v0  torque  1 episodes  300 steps" in capsys.readouterr().out
    assert _cli("show", "me/line-v2") == 0
    assert json.loads(capsys.readouterr().out)["dataset_id"] == "me/line-v2"
    before = sorted(p.name for p in _store.rglob("*"))
    for argv, message in (
        (("create", "--env", line, "--id", "me/line-v2"), "--id me/line-v2: the dataset exists; pass --force"),
        (("create", "--env", line, "--id", "line"), "--id 'line': not a Minari dataset ID; expected namespace/name-vN"),
        (("create", "--env", line, "--id", "a/line-v0"), "--id 'a/line-v0': not a Minari dataset ID"),  # Minari's rule
        (("create", "--env", line, "--id", "me/line"), "--id 'me/line': not a Minari dataset ID"),
        (("create", "--env", "cobot7/Nope-v0"), "--env: expected a cobot7 env ID"),
        (("create", "--env", line, "--episodes", "0"), "--episodes: expected a number of episodes >= 1"),
        (("show", "me/other-v0"), "ID me/other-v0: no such local dataset; expected one of: me/line-v2"),
        (("create",), "create: expected --env ID (or --recipe FILE)"),
    ):
        assert _cli(*argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"cobot7 dataset: error: {message}") and err.count("\n") == 1, err
    assert sorted(p.name for p in _store.rglob("*")) == before  # nothing written
    from cobot7_env.cli.app import main

    monkeypatch.chdir(tmp_path)  # where `cobot7 bc` would write runs/
    assert main(["bc", "--env", "cobot7/Reach-v0", "--dataset", "me/line-v2"]) == 2
    assert capsys.readouterr().err == (
        "cobot7 bc: error: --dataset me/line-v2: collected on cobot7/TrackLine-v0, expected --env cobot7/Reach-v0\n"
    )
    assert not (tmp_path / "runs").exists()
    assert _cli("delete", "me/line-v2") == 0 and datasets.minari.list_local_datasets() == {}


def test_recipe_expands_axes_and_refuses_before_making_anything(tmp_path, capsys):
    from cobot7_agents.dataset_cli import read_recipe

    jobs = read_recipe("agents/recipes/standard.yaml")
    assert len(jobs) == 24 and {(j["env"], j["control"], j["mismatch"]) for j in jobs} == {
        (e, c, m) for e in ENV_IDS for c in ("torque", "residual", "task") for m in (False, True)
    }
    recipe = tmp_path / "r.yaml"
    recipe.write_text("episodes: 1\nref_episodes: 1\ndatasets:\n  - {env: cobot7/Reach-v0, control: [task, torque]}\n")
    _make("cobot7/Reach-v0", "torque", episodes=1)  # cobot7/reach-torque-expert-v0 exists
    assert _cli("create", "--recipe", str(recipe)) == 2
    assert "cobot7/reach-torque-expert-v0 exist; pass --force" in capsys.readouterr().err
    assert sorted(datasets.minari.list_local_datasets()) == ["cobot7/reach-torque-expert-v0"]
    for text, message in (
        ("datasets:\n  - {env: cobot7/Reach-v0, colour: red}\n", "datasets[0]: unknown key 'colour'"),
        ("datasets:\n  - {env: cobot7/Reach-v0, control: fast}\n", "datasets[0]: control 'fast'"),
        ("datasets: 3\n", "expected a mapping with a list 'datasets'"),
    ):
        recipe.write_text(text)
        with pytest.raises(Cobot7ValueError, match=re.escape(message)):
            read_recipe(recipe)


@pytest.mark.slow  # the trained runs
def test_a_runs_episodes_and_a_run_of_another_env(trained, capsys):
    _, runs_ = trained
    sac = runs_["sac"]  # Reach-v0, task mode
    assert _cli("create", "--env", "cobot7/TrackLine-v0", "--policy", str(sac)) == 2
    err = capsys.readouterr().err
    assert err == f"cobot7 dataset: error: --policy {sac}: trained on cobot7/Reach-v0 (its config.yaml), expected --env cobot7/TrackLine-v0\n"
    assert _cli("create", "--env", "cobot7/Reach-v0", "--policy", str(sac), "--control", "torque") == 2
    assert "trained in 'task' mode, expected --control torque" in capsys.readouterr().err
    ds = datasets.create("cobot7/Reach-v0", policy=str(sac), episodes=2, ref_episodes=1,
                         extra_env_kwargs=SHORT, log=lambda *_: None)
    assert ds.spec.dataset_id == "cobot7/reach-task-sac-s0-v0" and ds.storage.metadata["algorithm_name"].startswith("sac")
    obs, rewards = datasets.replay(ds, 0)
    assert _same(obs, next(iter(ds.iterate_episodes([0]))).observations)


@pytest.mark.slow  # trains
def test_bc_trains_from_a_minari_dataset(tmp_path):
    from cobot7_agents import imitation

    ds = _make("cobot7/Reach-v0", "task", plant="pybullet", episodes=3, extra={"max_episode_steps": 20})
    log = []
    out = imitation.train_bc("cobot7/Reach-v0", out=tmp_path / "bc", dataset_id=ds.spec.dataset_id, epochs=3,
                             hyperparams={"policy_kwargs": {"net_arch": [16]}}, log=log.append)
    assert log[0] == "loaded 60 expert steps from cobot7/reach-task-expert-v0"
    assert (out / "model.zip").is_file()
    with pytest.raises(Cobot7ValueError, match="collected on cobot7/Reach-v0, expected --env cobot7/TrackLine-v0"):
        imitation.train_bc("cobot7/TrackLine-v0", out=tmp_path / "bc2", dataset_id=ds.spec.dataset_id, epochs=1)
    assert not (tmp_path / "bc2").exists()


def test_without_the_extra_it_is_one_line_naming_the_pip_command(monkeypatch, capsys):
    import sys

    import cobot7_agents

    monkeypatch.delitem(sys.modules, "cobot7_agents.datasets")
    monkeypatch.delattr(cobot7_agents, "datasets")  # else `from . import datasets` finds it
    monkeypatch.setitem(sys.modules, "minari", None)  # as if not installed: its import fails
    assert _cli("list") == 2
    assert capsys.readouterr().err == (
        "cobot7 dataset: error: needs the datasets extra (minari is not installed): pip install 'cobot7-env[datasets]'\n"
    )


def test_a_dataset_is_recorded_alike_after_rl_zoo3_patched_gymnasiums_time_limit():
    # rl_zoo3.gym_patches replaces gymnasium's TimeLimit with one that adds "TimeLimit.truncated"
    # to the last step's info; the recording must keep one set of info keys (and not fail).
    pytest.importorskip("rl_zoo3")
    import gymnasium as gym

    homes = (gym.wrappers, gym.wrappers.common, gym.envs.registration)
    originals = [home.TimeLimit for home in homes]
    import rl_zoo3.gym_patches  # noqa: F401  (the patch, process-wide, as any rl_zoo3 import does)

    try:
        assert gym.envs.registration.TimeLimit.__name__ == "PatchedTimeLimit"
        ds = _make("cobot7/Reach-v0", "task", episodes=1)
        (episode,) = list(ds.iterate_episodes())
        assert "TimeLimit.truncated" not in episode.infos and len(episode.actions) == SHORT["max_episode_steps"]
    finally:
        for home, original in zip(homes, originals):
            home.TimeLimit = original


def test_the_agents_recipe_names_cells_of_the_shipped_transfer_grid():
    # a cell's directory is its hash: the recipe's runs are what the grid trains on any machine,
    # each in the control mode, task and plant it was trained for
    from cobot7_agents import grid as gridmod
    from cobot7_agents.dataset_cli import read_recipe

    cells = {c.name: c for c in gridmod.cells(gridmod.load_grid("agents/grids/transfer.yaml"))}
    jobs = read_recipe("agents/recipes/agents.yaml")
    assert len(jobs) == 3 and {j["mismatch"] for j in jobs} == {False, True}
    for job in jobs:
        parent, name = job["policy"].rsplit("/", 1)
        assert parent == "runs/sweep_transfer/cells" and name in cells, job["policy"]
        cfg = cells[name].cfg
        assert (cfg["env_id"], cfg["env_kwargs"]["control"]) == (job["env"], job["control"])
