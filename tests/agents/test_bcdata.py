"""cobot7_agents.bcdata: the expert data set as a file, and a corrupt or foreign one as one error."""
from __future__ import annotations

import types

import numpy as np
import pytest
from gymnasium import spaces

from cobot7_agents.bcdata import check_fits, load_npz, save_data
from cobot7_env.errors import Cobot7ValueError


def _data(n=5, obs=8, act=7):
    return {"observations": np.ones((n, obs), np.float32), "actions": np.zeros((n, act), np.float32),
            "episode_starts": np.zeros(n, bool)}


def _env(obs=8, act=7):
    return types.SimpleNamespace(observation_space=spaces.Box(-1, 1, (obs,)), action_space=spaces.Box(-1, 1, (act,)),
                                 spec=types.SimpleNamespace(id="cobot7/TrackLine-v0"))


def test_save_and_load_round_trip(tmp_path):
    save_data(tmp_path / "d.npz", _data())
    back = load_npz(tmp_path / "d.npz")
    assert {k: v.shape for k, v in back.items()} == {"observations": (5, 8), "actions": (5, 7), "episode_starts": (5,)}


def _flip(path, at: float):
    data = bytearray(path.read_bytes())
    data[int(len(data) * at)] ^= 0xFF
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("spoil, what", [
    (lambda p: p.write_bytes(b"garbage"), "ValueError"),
    (lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]), "BadZipFile"),
    (lambda p: p.write_bytes(b""), "EOFError"),
    (lambda p: _flip(p, 0.5), "BadZipFile"),
])
def test_a_corrupt_file_is_one_error_naming_data(tmp_path, spoil, what):
    path = tmp_path / "d.npz"
    save_data(path, _data(200))
    spoil(path)
    with pytest.raises(Cobot7ValueError, match=rf"^--data {path}: not a readable \.npz \({what}"):
        load_npz(path)


def test_pickled_objects_are_refused(tmp_path):
    path = tmp_path / "d.npz"
    np.savez(path, observations=np.ones((1, 8)), actions=np.zeros((1, 7)), episode_starts=np.array([object()]))
    with pytest.raises(Cobot7ValueError, match="not a readable .npz .ValueError: Object arrays cannot be loaded"):
        load_npz(path)


@pytest.mark.parametrize("data, what", [
    (_data(obs=34), "observations of shape (34,), the env's (8,)"),
    (_data(act=6), "actions of shape (6,), the env's (7,)"),
    ({**_data(), "episode_starts": np.zeros(4, bool)}, "arrays of different lengths [4, 5]"),
])
def test_data_that_does_not_fit_the_env_is_one_error(data, what):
    with pytest.raises(Cobot7ValueError) as info:
        check_fits("d.npz", data, _env())
    assert str(info.value).startswith("--data d.npz: does not fit cobot7/TrackLine-v0 (") and what in str(info.value)
    check_fits("d.npz", _data(), _env())  # what fits passes
