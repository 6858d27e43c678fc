"""`NativeVecEnv`: SB3's VecEnv on the native vector env's one C call (``cobot7 train --vec native``)."""

from __future__ import annotations

from stable_baselines3.common.vec_env import DummyVecEnv

from cobot7_env.envs.vector import check_threads, clear_stages, step_arms


class NativeVecEnv(DummyVecEnv):
    """SB3's DummyVecEnv of cobot7 envs whose ``step_wait`` first runs every arm's ideal-plant physics
    in one C call (:func:`cobot7_env.envs.vector.step_arms`), then steps each env and autoresets it
    as DummyVecEnv does: the same bits and the same wrappers (each rank's SeededResets and Monitor),
    so a run, and its resume, on either is the other's to the bit.

    Args:
        env_fns: the env factories (:func:`cobot7_agents.vecenv.build_vec_env`'s).
        num_threads: the threads the C call splits the arms over (None: ``os.cpu_count()``).
    """

    def __init__(self, env_fns: list, num_threads: int | None = None):
        self.num_threads = check_threads(num_threads)
        super().__init__(env_fns)

    def step_wait(self):
        try:
            step_arms(self.envs, list(self.actions), self.num_threads)
            return super().step_wait()
        finally:
            clear_stages(self.envs)
