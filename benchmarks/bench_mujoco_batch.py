"""Would MuJoCo's batched stepping pay for the native vector env? (issue 24, item 5)

    python benchmarks/bench_mujoco_batch.py [--envs 16] [--steps 200] [--rounds 5] [--reps 200]

For Reach-v0 and TrackLine-v0 on ``plant="mujoco"``, ``--envs`` arms, torque and residual modes,
uniform random actions (seed 0), resets included:

(a) today's vector step: Gymnasium's SyncVectorEnv and the native env (``vectorization_mode=
    "vector_entry_point"``: for MuJoCo arms the same steps), ms per vector step, interleaved round
    by round (the order reversed every other round), medians; and the share of a SyncVectorEnv step
    that ``mj_step`` takes (cProfile's time in it over the profiled run's, and that time over the
    unprofiled step's: cProfile slows the Python around it, not the call).
(b) the physics alone, as the plant runs it, from states the envs reached: each arm's
    ``step_many(tau, n_ticks)`` (torque mode: one ``mj_step(m, d, n)``) or ``n_ticks`` ``step(tau)``
    calls (residual mode's tick loop), the arms one after another.
(c) MuJoCo's batched stepping of the same arms from the same states: ``mujoco.rollout.Rollout``
    (``nthread`` 0, the calling thread, and ``os.cpu_count()``) with the torque held over the step,
    and ``mujoco.batch.Batch`` (3.17's; ``set_models`` with the arms' own models, ``step(nstep=n)``;
    residual mode: ``n`` calls of ``step()``, one a tick, the torque of each tick set between them),
    after checking that each gives the same bits as (b) (qpos, qvel, time and, for Batch, the solver's
    warm start: ``mjSTATE_INTEGRATION``).

Then the bound on what batching can gain: 1 / (1 - s + s_b), s the physics share of a vector step
(mj_step's cProfile time per step over the unprofiled step (a)) and s_b = s x (the best
bit-identical (c) over (b)): the batched physics' share; and 1 / (1 - s), what a batch that took no
time at all (infinitely many free cores) would gain. Prints JSON lines and a Markdown table; names
the CPU and its cores.
"""

from __future__ import annotations

import cProfile
import json
import os
import pstats
import statistics
import time

import gymnasium as gym
import numpy as np
from bench_vecenv import cpu_name, vector_parser

import cobot7_env.envs  # noqa: F401  (registers the IDs)

IDS = ("cobot7/Reach-v0", "cobot7/TrackLine-v0")
MODES = ("torque", "residual")


def _make(env_id: str, mode: str, n_envs: int, vectorization_mode: str):
    return gym.make_vec(env_id, n_envs, vectorization_mode=vectorization_mode, plant="mujoco", control=mode)


def _actions(env, steps: int) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1, 1, (steps, *env.action_space.shape)).astype(np.float32)


def step_ms(env, steps: int) -> float:
    """Wall ms per vector step over ``steps`` steps from ``reset(seed=0)``."""
    actions = _actions(env, steps)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    return 1e3 * (time.perf_counter() - t0) / steps


def mj_step_profiled(env, steps: int) -> tuple[float, float]:
    """(mj_step's cProfile seconds per vector step, the profiled run's seconds per vector step)."""
    actions = _actions(env, steps)
    env.reset(seed=0)
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    for a in actions:
        env.step(a)
    prof.disable()
    total = time.perf_counter() - t0
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]  # pstats' own table
    inside = sum(v[2] for k, v in stats.items() if k[2] == "<built-in method mujoco._functions.mj_step>")
    return inside / steps, total / steps


def arms_at_work(env_id: str, mode: str, n_envs: int, warm: int):
    """A SyncVectorEnv of the arms after ``warm`` random steps, every arm mid-episode (one that
    just ended reset afresh): the states (b) and (c) start from."""
    env = _make(env_id, mode, n_envs, "sync")
    env.reset(seed=1)
    for a in _actions(env, warm):
        env.step(a)
    for i, e in enumerate(env.envs):  # one that just ended starts afresh: every arm mid-episode
        if e.unwrapped._ended is not None:
            e.reset(seed=100 + i)
    return env


class Physics:
    """The arms' physics, one action step from saved states, every way (b) and (c) run it."""

    def __init__(self, env, mode: str):
        import mujoco
        from mujoco import batch, rollout

        self.mj, self.mode = mujoco, mode
        self.arms = [e.unwrapped.robot for e in env.envs]
        self.plants = [a.plant for a in self.arms]
        self.n = self.arms[0].n_ticks
        self.models = [p.mj_model for p in self.plants]
        self.datas = [p.mj_data for p in self.plants]
        self.spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self.fp = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self.saved = np.stack([self._get(m, d, self.spec) for m, d in zip(self.models, self.datas)])
        rng = np.random.default_rng(2)
        tau_max = np.asarray(self.arms[0].model.tau_max)
        # residual mode: a torque per tick (what its feedback law would give is a state's; any
        # sequence serves to time and compare the stepping)
        self.tau = rng.uniform(-1, 1, (len(self.arms), self.n, 7)) * tau_max
        if mode == "torque":
            self.tau[:] = self.tau[:, :1]
        self.saved_fullphysics, self.saved_warmstart = self.states(self.fp), np.zeros((len(self.arms), 7))
        self.rollouts = {k: rollout.Rollout(nthread=k) for k in sorted({0, os.cpu_count() or 1})}
        self.rdata = {k: [mujoco.MjData(self.models[0]) for _ in range(max(1, k))] for k in self.rollouts}
        self.batches = {}
        for k in sorted({1, os.cpu_count() or 1}):
            b = batch.Batch(self.models[0], len(self.arms), nthread=k, persistent=True)
            b.set_models(self.models)
            self.batches[k] = b

    def _get(self, m, d, spec) -> np.ndarray:
        s = np.empty(self.mj.mj_stateSize(m, spec))
        self.mj.mj_getState(m, d, s, spec)
        return s

    def restore(self) -> None:
        for m, d, s in zip(self.models, self.datas, self.saved):
            self.mj.mj_setState(m, d, s, self.spec)

    def states(self, spec=None) -> np.ndarray:
        spec = self.spec if spec is None else spec
        return np.stack([self._get(m, d, spec) for m, d in zip(self.models, self.datas)])

    def plant_loop(self) -> None:
        """(b): as the plant runs it (``step_many`` in torque mode, a ``step`` a tick in residual)."""
        if self.mode == "torque":
            for p, t in zip(self.plants, self.tau):
                p.step_many(t[0], self.n)
        else:
            for k in range(self.n):
                for p, t in zip(self.plants, self.tau):
                    p.step(t[k])

    def rollout(self, nthread: int) -> np.ndarray:
        """(c) with ``mujoco.rollout``: the final FULLPHYSICS state of each arm (time, qpos, qvel)."""
        init = self.saved_fullphysics
        warm = self.saved_warmstart
        state, _ = self.rollouts[nthread].rollout(
            self.models, self.rdata[nthread], init, self.tau, initial_warmstart=warm
        )
        return state[:, -1]

    def batch_step(self, nthread: int) -> None:
        """(c) with ``mujoco.batch.Batch``: the saved states loaded, the step, in its rows."""
        b = self.batches[nthread]
        b.state[:] = self.saved
        ctrl = b.bind("ctrl")
        if self.mode == "torque":
            ctrl[:] = self.tau[:, 0]
            b.step(nstep=self.n)
        else:
            for k in range(self.n):
                ctrl[:] = self.tau[:, k]
                b.step()

    def prepare(self) -> None:
        self.restore()
        self.saved_fullphysics = self.states(self.fp)
        self.saved_warmstart = np.stack([d.qacc_warmstart.copy() for d in self.datas])

    def check_bits(self) -> dict[str, bool]:
        """Each batched way's states against the plant loop's, to the bit."""
        self.prepare()
        self.plant_loop()
        ref, ref_fp = self.states(), self.states(self.fp)
        self.restore()
        same = {}
        if self.mode == "torque":
            for k in self.rollouts:
                same[f"rollout nthread={k}"] = np.array_equal(self.rollout(k), ref_fp)
        for k, b in self.batches.items():
            self.batch_step(k)
            same[f"Batch nthread={k}"] = np.array_equal(b.state, ref)
        return same

    def timings(self, reps: int) -> dict[str, float]:
        """ms per action step of all the arms, each way (median of ``reps``, states restored between)."""
        ways = {"plant loop": self.plant_loop}
        if self.mode == "torque":
            ways.update({f"rollout nthread={k}": (lambda k=k: self.rollout(k)) for k in self.rollouts})
        ways.update({f"Batch nthread={k}": (lambda k=k: self.batch_step(k)) for k in self.batches})
        times: dict[str, list[float]] = {w: [] for w in ways}
        for r in range(reps):
            for w in list(ways) if r % 2 == 0 else list(ways)[::-1]:
                self.prepare()
                t0 = time.perf_counter()
                ways[w]()
                times[w].append(1e3 * (time.perf_counter() - t0))
        self.restore()
        return {w: statistics.median(v) for w, v in times.items()}


def main(argv=None) -> None:
    ap = vector_parser(__doc__, 200)
    ap.add_argument("--reps", type=int, default=200, help="timed action steps of (b) and (c) per way")
    args = ap.parse_args(argv)
    import mujoco

    print(json.dumps({"cpu": cpu_name(), "envs": args.envs, "mujoco": mujoco.__version__, "joint_limits": "terminate"}))
    rows = []
    for env_id in IDS:
        for mode in MODES:
            envs = {
                k: _make(env_id, mode, args.envs, v) for k, v in (("sync", "sync"), ("native", "vector_entry_point"))
            }
            ms: dict[str, list[float]] = {k: [] for k in envs}
            prof: list[tuple[float, float]] = []
            for r in range(args.rounds):
                for k in list(envs) if r % 2 == 0 else list(envs)[::-1]:
                    ms[k].append(step_ms(envs[k], args.steps))
                prof.append(mj_step_profiled(envs["sync"], args.steps))
            for e in envs.values():
                e.close()
            a = statistics.median(ms["sync"])
            in_prof = statistics.median(p[0] / p[1] for p in prof)
            mj_ms = 1e3 * statistics.median(p[0] for p in prof)
            work = arms_at_work(env_id, mode, args.envs, 20)
            phys = Physics(work, mode)
            bits = phys.check_bits()
            t = phys.timings(args.reps)
            work.close()
            ok = [w for w, same in bits.items() if same]
            best = min(ok, key=lambda w: t[w]) if ok else None
            s = mj_ms / a
            s_b = s * t[best] / t["plant loop"] if best else s
            bound, ideal = 1 / (1 - s + s_b), 1 / (1 - s)
            line = {
                "id": env_id,
                "mode": mode,
                "vector_step_ms": {k: [round(x, 3) for x in v] for k, v in ms.items()},
                "mj_step_cprofile_share": round(in_prof, 3),
                "mj_step_ms_per_vector_step": round(mj_ms, 3),
                "physics_ms": {w: round(x, 3) for w, x in t.items()},
                "bit_identical": bits,
                "bound": round(bound, 3),
                "bound_free_batch": round(ideal, 3),
            }
            print(json.dumps(line), flush=True)
            rows.append((env_id, mode, a, statistics.median(ms["native"]), in_prof, t, best, s, bound, ideal))
    print(f"\n{args.envs} MuJoCo arms; {cpu_name()}; mujoco {mujoco.__version__}\n")
    print(
        "| ID, mode | (a) sync / native ms | mj_step share s: of the profiled run / of (a) | (b) plant loop ms "
        "| (c) ms, each way | best batched | bound | bound, a free batch |\n|---|---|---|---|---|---|---:|---:|"
    )
    for env_id, mode, a, nat, in_prof, t, best, s, bound, ideal in rows:
        ways = ", ".join(f"{w} {x:.3f}" for w, x in t.items() if w != "plant loop")
        print(
            f"| {env_id.split('/')[1]}, {mode} | {a:.3f} / {nat:.3f} | {100 * in_prof:.0f} % / {100 * s:.0f} % "
            f"| {t['plant loop']:.3f} | {ways} | {best} | {bound:.2f}x | {ideal:.2f}x |"
        )


if __name__ == "__main__":
    main()
