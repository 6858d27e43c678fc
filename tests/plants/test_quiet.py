"""quiet_fds (cobot7_env.plants.quiet): silencing fd 1 and 2 from many threads at once leaves them
where they were; envs and plants of every engine made, stepped and closed in threads give the
serial runs' numbers."""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import gymnasium as gym
import numpy as np
import pytest

import cobot7_env.envs  # noqa: F401  (registers the IDs)
from cobot7_env.model import Model
from cobot7_env.plants.quiet import quiet_fds, same_cwd, silenced

THREADS = 4


def _where(fd: int) -> tuple[int, int]:
    st = os.fstat(fd)
    return st.st_dev, st.st_ino


def test_nested_callers_and_an_exception_restore_the_descriptors(capfd):
    before = [_where(1), _where(2)]
    os.write(1, b"before\n")
    with pytest.raises(RuntimeError, match="inside"), quiet_fds(1, 2):
        null = os.stat(os.devnull)
        assert _where(1) == _where(2) == (null.st_dev, null.st_ino)
        with quiet_fds(1):
            assert silenced() == {1: 2, 2: 1}
            os.write(1, b"dropped\n")
        assert silenced() == {1: 1, 2: 1}
        raise RuntimeError("inside")
    os.write(1, b"after\n")
    assert silenced() == {} and [_where(1), _where(2)] == before
    assert capfd.readouterr().out == "before\nafter\n"


def test_threads_entering_and_leaving_at_random_leave_stdout_and_stderr(capfd):
    """The race of a save-and-restore per caller: without the shared count, the second thread in
    saves the first one's /dev/null and puts it back last (4 threads: stdout left on /dev/null)."""
    before = [_where(1), _where(2)]
    start = threading.Barrier(THREADS)

    def work(seed: int) -> None:
        rng = np.random.default_rng(seed)
        start.wait()
        for _ in range(200):
            fds = [int(fd) for fd in rng.permutation([1, 2])[: rng.integers(1, 3)]]
            with quiet_fds(*fds):
                for fd in fds:  # silenced while this thread is inside, whoever else is
                    os.write(fd, b"x")

    with ThreadPoolExecutor(THREADS) as ex:
        list(ex.map(work, range(THREADS)))
    assert silenced() == {} and [_where(1), _where(2)] == before
    os.write(1, b"still here\n")
    assert capfd.readouterr() == ("still here\n", "")


def _episode(env_id: str, plant: str, seed: int) -> np.ndarray:
    env = gym.make(env_id, plant=plant, control="residual")
    try:
        obs, _ = env.reset(seed=seed)
        rng, out = np.random.default_rng(seed), [obs]
        for _ in range(5):
            out.append(env.step(rng.uniform(-1, 1, 7).astype(np.float32))[0])
        return np.array([np.concatenate([o[k] for k in sorted(o)]) if isinstance(o, dict) else o for o in out])
    finally:
        env.close()


@pytest.mark.parametrize("plant", ["pybullet", "mujoco", "ideal"])
def test_envs_made_stepped_and_closed_in_threads_equal_serial_runs(plant):
    if plant == "mujoco":
        pytest.importorskip("mujoco")
    before = [_where(1), _where(2)]
    jobs = [(env_id, plant, seed) for seed in range(2) for env_id in ("cobot7/TrackLine-v0", "cobot7/Reach-v0")]
    serial = [_episode(*job) for job in jobs]
    with ThreadPoolExecutor(THREADS) as ex:
        threaded = list(ex.map(lambda job: _episode(*job), jobs * 2))
    for a, b in zip(serial * 2, threaded):
        np.testing.assert_array_equal(a, b, strict=True)
    assert [_where(1), _where(2)] == before and silenced() == {}


def test_pybullet_plants_in_threads_leave_stdout(model: Model):
    """PyBullet's connect is the one engine call silenced: its plants from 4 threads at once."""
    from cobot7_env.plants.pybullet import PyBulletPlant

    before = [_where(1), _where(2)]

    def work(_) -> None:
        for _ in range(5):
            PyBulletPlant(model).close()

    with ThreadPoolExecutor(THREADS) as ex:
        list(ex.map(work, range(THREADS)))
    assert [_where(1), _where(2)] == before and silenced() == {}


def test_same_cwd_puts_the_working_directory_back_and_serialises_its_callers(tmp_path):
    here, inside, order = os.getcwd(), threading.Event(), []

    def wander(name: str) -> None:
        with same_cwd():
            order.append(f"{name} in")
            inside.set()
            os.chdir(tmp_path)
            threading.Event().wait(0.05)  # the other thread tries to enter meanwhile
            order.append(f"{name} out")

    first = threading.Thread(target=wander, args=("a",))
    first.start()
    inside.wait()
    wander("b")
    first.join()
    assert os.getcwd() == here and order == ["a in", "a out", "b in", "b out"]
