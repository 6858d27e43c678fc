"""cobot7_agents.grid: axes and shared values, exclude, the checks (one error naming the key and
the value, before anything is trained) and the cell hash (the config file's contents included)."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from cobot7_env.errors import Cobot7Error, Cobot7ValueError  # noqa: E402

from cobot7_agents import config as cfgmod  # noqa: E402
from cobot7_agents import grid as gridmod  # noqa: E402

from .common import LINE, REACH  # noqa: E402

BASE = f"env: {REACH}\ncontrol: task\nsteps: 300\n"


def _grid(tmp_path, text: str, name: str = "grid.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_axes_shared_values_and_exclude(tmp_path):
    path = _grid(tmp_path, BASE + "algo: [sac, td3]\nseed: [0, 1, 2]\nhyperparams: {gamma: 0.9}\n"
                 "env_kwargs: [{max_episode_steps: 50}, {max_episode_steps: 80}]\n"
                 "exclude:\n  - {algo: td3, seed: [1, 2]}\n  - {algo: sac, env_kwargs: {max_episode_steps: 80}}\n")
    grid = gridmod.load_grid(path)
    assert grid.axes == ("algo", "seed", "env_kwargs")  # in the file's order; hyperparams (a mapping) is shared
    combos = gridmod.combinations(grid)
    assert [(c["algo"], c["seed"], c["env_kwargs"]["max_episode_steps"]) for c in combos] == [
        ("sac", 0, 50), ("sac", 1, 50), ("sac", 2, 50), ("td3", 0, 50), ("td3", 0, 80)]
    assert all(c["hyperparams"] == {"gamma": 0.9} for c in combos)
    cells = gridmod.cells(grid)
    assert len({c.hash for c in cells}) == len(cells) == 5
    assert cells[0].name == f"sac_reach_task_s0-{cells[0].hash[:12]}" and cells[0].target == 300
    assert cells[0].cfg["gamma"] == 0.9 and cells[0].cfg["env_kwargs"]["max_episode_steps"] == 50
    assert grid.evaluation == gridmod.EVAL_DEFAULTS


def test_engines_take_a_list_and_a_list_of_lists_is_their_axis(tmp_path):
    grid = gridmod.load_grid(_grid(tmp_path, f"algo: sac\nenv: {LINE}\ncontrol: residual\nsteps: 300\n"
                                   "engines: [[pybullet], [pybullet, ideal]]\n"))
    assert grid.axes == ("engines",)
    one, both = gridmod.cells(grid)
    assert one.cfg["engines"] == ["pybullet"] and one.cfg["n_envs"] == 1 and one.cfg["gradient_steps"] == 1
    assert both.cfg["engines"] == ["pybullet", "ideal"] and both.cfg["n_envs"] == 2 and both.cfg["gradient_steps"] == 2
    shared = gridmod.load_grid(_grid(tmp_path, f"algo: [sac, td3]\nenv: {LINE}\nsteps: 300\nengines: [ideal, mujoco]\n"))
    assert shared.axes == ("algo",) and all(c.cfg["engines"] == ["ideal", "mujoco"] for c in gridmod.cells(shared))
    # a grid without engines resolves as before: no key, the same hash
    plain = gridmod.cells(gridmod.load_grid(_grid(tmp_path, f"algo: sac\nenv: {LINE}\nsteps: 300\n")))[0]
    assert "engines" not in plain.cfg
    with pytest.raises(Cobot7ValueError, match=r"engines: expected engines of pybullet, mujoco, ideal, fmu, got 'moon'"):
        gridmod.load_grid(_grid(tmp_path, f"algo: sac\nenv: {LINE}\nengines: [[moon]]\n"))


def test_dotted_keys_nest_and_alike_combinations_are_one_cell(tmp_path):
    # control null is the config's (task for sac_reach): both resolve to the same run
    grid = gridmod.load_grid(_grid(tmp_path, f"algo: sac\nenv: {REACH}\ncontrol: [task, null]\nsteps: 300\n"
                                   "hyperparams: {policy_kwargs.net_arch: [16]}\n"))
    cells = gridmod.cells(grid)
    assert len(gridmod.combinations(grid)) == 2 and len(cells) == 1
    assert cells[0].cfg["policy_kwargs"]["net_arch"] == [16]


def test_the_hash_follows_the_config_files_contents_not_its_path(tmp_path):
    recipe = tmp_path / "a" / "sac.yaml"
    recipe.parent.mkdir()
    shutil.copy(cfgmod.config_path("sac", REACH), recipe)
    text = f"algo: sac\n{BASE}config: a/sac.yaml\n"

    def digest(grid_text=text, folder=tmp_path):
        return gridmod.cells(gridmod.load_grid(_grid(folder, grid_text)))[0].hash

    shipped = digest(f"algo: sac\n{BASE}")
    first = digest()
    assert first == shipped  # the same contents, another path
    moved = tmp_path / "b"
    (moved / "a").mkdir(parents=True)
    shutil.copy(recipe, moved / "a" / "sac.yaml")
    assert digest(folder=moved) == first
    recipe.write_text(recipe.read_text().replace("gamma: 0.95", "gamma: 0.9"))
    edited = digest()
    assert edited != first
    recipe.write_text(recipe.read_text() + "# a comment is an edit too\n")
    assert digest() not in (first, edited)
    assert digest(text + "eval: {episodes: 3}\n") != digest()  # the evaluation is part of the cell
    assert digest(text + "seed: 1\n") != digest()


@pytest.mark.parametrize("text, message", [
    ("algos: [sac]\n", "'algos' (= ['sac']): not a grid key; expected one of algo, env,"),
    (f"env: {REACH}\n", "algo: missing"),
    ("algo: [sac, dqn]\n" + BASE, "algo: expected one of sac, td3, ppo, tqc, crossq, got 'dqn'"),
    ("algo: sac\nenv: cobot7/Nope-v0\n", "env: expected a cobot7 env ID"),
    ("algo: sac\n" + BASE + "seed: [0, -1]\n", "seed: expected a seed (an integer >= 0), got -1"),
    ("algo: sac\n" + BASE + "seed: true\n", "seed: expected a seed (an integer >= 0), got True"),
    ("algo: sac\n" + BASE.replace("300", "0"),
     "steps: expected a number of env steps (an integer >= 1, or null), got 0"),
    ("algo: []\n" + BASE, "algo: expected a value or a non-empty list of values (an axis), got []"),
    ("algo: [sac, sac]\n" + BASE, "algo: expected an axis without repeated values ('sac' twice)"),
    ("algo: sac\n" + BASE.replace("task", "joint"), "control: expected one of torque, residual, task"),
    ("algo: sac\n" + BASE + "mismatch: 1\n", "mismatch: expected true or false, got 1"),
    ("algo: sac\n" + BASE + "randomize: yes please\n", "randomize: expected true or false, got 'yes please'"),
    ("algo: sac\n" + BASE + "eval: {engines: [moon]}\n", "eval.engines: expected engines of pybullet, mujoco, ideal, fmu"),
    ("algo: sac\n" + BASE + "eval: {plants: [nominal]}\n", "eval.plants: expected eval.engines beside it"),
    ("algo: sac\n" + BASE + "eval: {engines: [ideal], plants: [moon]}\n",
     "eval.plants: expected a list of some of nominal, mismatch, got ['moon']"),
    ("algo: sac\n" + BASE + "hyperparams: 3\n",
     "hyperparams: expected a mapping (or a list of mappings: an axis), got 3"),
    ("algo: sac\n" + BASE + "config: none.yaml\n", "config: expected a hyperparameter YAML"),
    ("algo: [sac, td3]\n" + BASE + "exclude: [{seed: 1}]\n",
     "exclude[0].seed: expected an axis of the grid (algo), got 1"),
    ("algo: [sac, td3]\n" + BASE + "exclude: [{algo: ppo}]\n", "exclude[0].algo: expected a value of the algo axis"),
    ("algo: sac\n" + BASE + "exclude: {algo: sac}\n", "exclude: expected a list of partial combinations"),
    ("algo: [sac]\n" + BASE + "exclude: [{algo: sac}]\n", "exclude drops every combination; nothing to train"),
    ("algo: sac\n" + BASE + "eval: {episode: 3}\n", "eval.episode (= 3): not an eval key; expected one of episodes,"),
    ("algo: sac\n" + BASE + "eval: {episodes: 0}\n",
     "eval.episodes: expected a number of episodes (an integer >= 1), got 0"),
    ("algo: [sac, td3]\n" + BASE + "hyperparams: {bogus: 1}\n", "cell algo=sac: 'bogus': not a sac hyperparameter"),
    ("algo: sac\n" + BASE + "env_kwargs: {foo: 1}\n",
     "cell (the only one): 'foo': not an env kwarg of cobot7/Reach-v0"),
    # sizes and rates that multiply work or memory, and env values the env refuses at make
    ("algo: sac\n" + BASE + "seed: [0, 4294967296]\n", "seed: expected an integer seed in 0 .. 2^32 - 1"),
    ("algo: [sac, td3]\n" + BASE + "hyperparams: {gamma: 1.5}\n", "cell algo=sac: gamma: expected a discount in (0, 1]"),
    ("algo: sac\n" + BASE + "hyperparams: {batch_size: 0}\n", "batch_size: expected an integer >= 1"),
    ("algo: sac\n" + BASE + "hyperparams: {buffer_size: 1000000000}\n",
     "buffer_size = 1000000000: 10^9 transitions held in memory; expected at most 10^7"),
    ("algo: sac\n" + BASE + "hyperparams: {policy_kwargs.net_arch: [100000]}\n",
     "policy_kwargs.net_arch: expected layer sizes in 1 .. 4096 (a layer holds units^2 weights: 10^10 here)"),
    ("algo: sac\n" + BASE + "env_kwargs: {payload_mass: 5000}\n",
     "cell (the only one): payload_mass: payload_mass = 5000 kg: expected a plausible value <= 1000 kg"),
    ("algo: sac\n" + BASE + "env_kwargs: {action_rate_hz: 0.000001}\n", "10^9 physics ticks per step"),
    ("algo: sac\n" + BASE + "eval: {episodes: 1000000000}\n", "eval.episodes: expected at most 10000 (a loop"),
    ("- algo\n", "expected a mapping of cobot7 train options, got a list"),
    ("algo: [sac\n", "expected YAML, got a syntax error"),
])
def test_a_bad_grid_is_one_error_naming_the_key_and_value(tmp_path, text, message):
    path = _grid(tmp_path, text)
    with pytest.raises(Cobot7Error) as err:
        gridmod.cells(gridmod.load_grid(path))
    assert str(err.value).startswith(f"{path}: ") and message in str(err.value), str(err.value)
    assert "\n" not in str(err.value)


def test_a_missing_grid_file_names_it(tmp_path):
    with pytest.raises(FileNotFoundError) as err:
        gridmod.load_grid(tmp_path / "none.yaml")
    assert str(err.value).startswith(f"GRID {tmp_path / 'none.yaml'}: no such grid file")
    assert isinstance(err.value, Cobot7Error) and not isinstance(err.value, Cobot7ValueError)


def test_the_shipped_readme_grid_is_the_readme_table_s_15_cells():
    """agents/grids/readme.yaml (the README's agents table): 5 seeds each of SAC+HER and TD3+HER
    on Reach in task mode for 20k steps and of residual SAC on TrackLine under the mismatch for
    50k steps, all evaluated on the README's 20 episodes (reset seeds 1000..1019)."""
    from importlib.resources import files

    cells = gridmod.cells(gridmod.load_grid(Path(str(files("cobot7_agents") / "grids" / "readme.yaml"))))
    kinds = sorted({(c.cfg["algo"], c.cfg["env_id"], c.cfg["env_kwargs"]["control"], c.cfg["mismatch"], c.target)
                    for c in cells})
    assert kinds == [("sac", "cobot7/Reach-v0", "task", False, 20000),
                     ("sac", "cobot7/TrackLine-v0", "residual", True, 50000),
                     ("td3", "cobot7/Reach-v0", "task", False, 20000)]
    assert len(cells) == 15 and sorted(c.cfg["seed"] for c in cells) == sorted(list(range(5)) * 3)
    assert sorted({Path(c.cfg["config_file"]).name for c in cells}) == ["sac_reach.yaml", "sac_track.yaml",
                                                                         "td3_reach.yaml"]  # the shipped recipes
    assert all(c.evaluation == {**gridmod.EVAL_DEFAULTS, "episodes": 20, "seed": 1000} for c in cells)


def test_randomize_and_the_engines_evaluation_are_options_a_grid_without_them_lacks(tmp_path):
    grid = gridmod.load_grid(_grid(tmp_path, f"algo: sac\nenv: {LINE}\ncontrol: residual\nsteps: 300\n"
                                   "mismatch: true\nrandomize: [false, true]\n"
                                   "eval: {engines: [ideal, fmu], plants: [nominal, mismatch]}\n"))
    fixed, drawn = gridmod.cells(grid)
    assert "randomize" not in fixed.cfg and "randomize" not in fixed.cfg["env_kwargs"]  # as before the option
    assert drawn.cfg["randomize"] is True and drawn.name.startswith("sac_trackline_residual_mismatch_rand_s0-")
    assert drawn.cfg["env_kwargs"]["randomize"] == {k: list(v) for k, v in cfgmod.RANDOMIZE.items()}
    assert grid.evaluation["engines"] == ["ideal", "fmu"] and grid.evaluation["plants"] == ["nominal", "mismatch"]
    plain = gridmod.load_grid(_grid(tmp_path, "algo: sac\n" + BASE, "plain.yaml"))
    assert plain.evaluation == gridmod.EVAL_DEFAULTS  # no engines key: the cells hash as before


def test_the_shipped_transfer_grid_is_issue_25s_rows():
    from importlib.resources import files

    from cobot7_agents.config import RANDOMIZE

    cells = gridmod.cells(gridmod.load_grid(Path(str(files("cobot7_agents") / "grids" / "transfer.yaml"))))
    rows = {}
    for c in cells:
        fraction = c.cfg["env_kwargs"].get("residual_fraction")
        nominal = c.cfg["env_kwargs"].get("randomize", {}).get("nominal_probability")
        if nominal is not None:  # the preset's ranges with one in four episodes on the nominal plant
            assert c.cfg["env_kwargs"]["randomize"] == {**{k: list(v) for k, v in RANDOMIZE.items()}, "nominal_probability": nominal}
            fraction = (fraction, nominal)
        key = (c.cfg["algo"], c.cfg["env_id"], c.cfg["env_kwargs"]["control"], c.cfg["mismatch"],
               c.cfg.get("randomize", False), tuple(c.cfg["engines"]), c.target,
               tuple(fraction) if isinstance(fraction, list) else fraction)
        rows.setdefault(key, []).append(c.cfg["seed"])
    assert all(sorted(seeds) == list(range(5)) for seeds in rows.values())
    all4, no7 = ("pybullet", "mujoco", "ideal", "fmu"), (0.25,) * 6 + (0.0,)
    assert sorted(rows, key=str) == sorted([
        ("sac", REACH, "task", False, False, ("pybullet",), 10000, None),
        ("td3", REACH, "task", False, False, ("pybullet",), 10000, None),
        ("tqc", REACH, "task", False, False, ("pybullet",), 10000, None),
        ("crossq", REACH, "task", False, False, ("pybullet",), 10000, None),  # no HER: the goal Dict flattened
        ("td3", REACH, "torque", False, False, ("pybullet",), 30000, None),
        ("sac", LINE, "residual", True, True, ("pybullet",), 50000, 0.25),
        ("sac", LINE, "residual", True, True, all4, 50000, 0.25),
        ("sac", LINE, "residual", True, True, all4, 50000, no7),  # the ablation row: no joint-7 residual
        ("sac", LINE, "residual", True, True, ("pybullet",), 50000, (0.25, 0.25)),  # with nominal episodes
        ("sac", LINE, "residual", True, True, all4, 50000, (0.25, 0.25))], key=str)
    torque = [c for c in cells if c.cfg["env_kwargs"]["control"] == "torque"]
    assert all(c.cfg["env_kwargs"]["joint_limits"] == "enforce" for c in torque)  # from scratch, stops held
    assert {c.cfg["checkpoint_freq"] for c in cells if c.cfg["env_id"] == REACH} == {1000}  # steps to 95 %
    assert {c.cfg.get("env_wrapper") for c in cells if c.cfg["algo"] == "crossq"} == {"gymnasium.wrappers.FlattenObservation"}
    assert {c.cfg.get("env_wrapper") for c in cells if c.cfg["algo"] != "crossq"} == {None}
    assert all(c.evaluation["engines"] == ["pybullet", "mujoco", "ideal", "fmu"] and c.evaluation["episodes"] == 20
               for c in cells)


def test_the_shipped_pixels_grid_is_issue_28s_pixel_result():
    from importlib.resources import files

    cells = gridmod.cells(gridmod.load_grid(Path(str(files("cobot7_agents") / "grids" / "pixels.yaml"))))
    rows = {c.target: c.cfg for c in cells}
    assert sorted(rows) == [10000, 20000]
    for cfg in rows.values():
        assert (cfg["algo"], cfg["env_id"], cfg["seed"], cfg["checkpoint_freq"]) == ("sac", REACH, 0, 1000)
        kwargs = cfg["env_kwargs"]
        assert (kwargs["control"], kwargs["obs_mode"], kwargs["image_size"], list(kwargs["cameras"])) == \
            ("task", "rgb", 84, ["scene"])  # fmt: skip
        assert cfg["policy_kwargs"]["features_extractor_class"] == "PixelGoalExtractor"
    with_her, blind = rows[10000], rows[20000]
    assert with_her["replay_buffer_class"] == "HerReplayBuffer" and with_her["policy_kwargs"]["share_features_extractor"]
    # the row that reads the hand from the picture: no HER (its goals are the pictures'), a CNN per network
    assert blind["policy_kwargs"]["features_extractor_kwargs"]["see_achieved_goal"] is False
    assert blind.get("replay_buffer_class") is None and blind["policy_kwargs"]["share_features_extractor"] is False


def test_a_grids_config_is_stored_relative_to_the_sweep(tmp_path):
    # the grid resolves `config` to an absolute path; what the sweep writes names it from the sweep
    from cobot7_agents import cell as cellmod
    from cobot7_agents import runs

    (tmp_path / "recipes").mkdir()
    shutil.copy(cfgmod.config_path("sac", REACH), tmp_path / "recipes" / "mine.yaml")
    path = _grid(tmp_path, f"algo: sac\nenv: {REACH}\ncontrol: task\nsteps: 300\nconfig: recipes/mine.yaml\n")
    (cell,) = gridmod.cells(gridmod.load_grid(path))
    assert Path(cell.params["config"]).is_absolute()
    sweep = tmp_path / "out"
    cellmod.prepare(cell, sweep / "cells" / cell.name, ["cobot7", "sweep", str(path)])
    stored = json.loads((sweep / "cells" / cell.name / "cell.json").read_text())["params"]["config"]
    assert stored == "../recipes/mine.yaml" and runs.resolve_path(stored, sweep) == tmp_path / "recipes" / "mine.yaml"
    assert runs.portable_params({"seed": 0}, sweep) == {"seed": 0}
