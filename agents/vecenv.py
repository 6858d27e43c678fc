"""The envs of a run: one monitored gymnasium env per rank (for a run across engines, rank r on
engine r % k: :mod:`cobot7_agents.engines`), every reset seeded from (seed, rank, episode) so that
a resumed run replays the same episodes, in a DummyVecEnv or, with ``vec="native"`` (``cobot7 train
--vec native``), in :class:`~cobot7_agents.nativevec.NativeVecEnv`, which runs the ideal-plant arms'
physics in one C call (:mod:`cobot7_env.envs.vector`) and is the same bits (and the VecNormalize
settings of a config)."""

from __future__ import annotations

from pathlib import Path

from cobot7_env.errors import Cobot7ValueError, require_one_of

from . import curves, runs, wrappers
from .envids import has_success

#: ``--vec``: SB3's DummyVecEnv (the default) or :class:`NativeVecEnv`.
VEC_KINDS = ("dummy", "native")
#: ``--vec-threads``' default: one thread, as torch trains on one (train.py) and a sweep runs one
#: process per core; on the 2-core benchmark machine, loaded, 2 threads gained little or lost
#: (BENCHMARKS.md, "The native vector env").
DEFAULT_VEC_THREADS = 1


def check_vec(vec, engines=None) -> str:
    """``--vec``: one of VEC_KINDS; "native" with ``engines`` (a run across engines) only where every
    engine is the ideal plant, the only one whose arms the native env steps in its C call."""
    require_one_of("--vec", vec, VEC_KINDS)
    others = [e for e in engines or () if e != "ideal"]
    if vec == "native" and others:
        raise Cobot7ValueError(
            f"--vec native: expected every engine to be ideal (its physics in one C call), got --engines "
            f"{' '.join(engines)}; use --vec dummy"
        )
    return vec


def check_vec_threads(threads) -> int | None:
    """``--vec-threads``: None (the run's config's, else DEFAULT_VEC_THREADS) or an int in [1,
    MAX_THREADS] (a string of one, as the command line gives it)."""
    from cobot7_env.envs.vector import MAX_THREADS

    if threads is None:
        return None
    value = threads
    if isinstance(threads, str):
        try:
            value = int(threads)
        except ValueError:
            value = None
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_THREADS:
        raise Cobot7ValueError(f"--vec-threads: expected an int in [1, {MAX_THREADS}], got {threads!r}")
    return value


def apply_vec(cfg: dict, vec: str | None, threads: int | None) -> None:
    """Record the run's vector env in ``cfg`` (what config.yaml holds, so a resume keeps it): ``vec``
    (None: the config's, else dummy) and for native its threads (None: the config's, else
    DEFAULT_VEC_THREADS); a dummy run's config has neither key, as before."""
    vec = vec or cfg.get("vec", "dummy")
    require_one_of("--vec", vec, VEC_KINDS)
    if vec != "native":
        if threads is not None:
            raise Cobot7ValueError(
                f"--vec-threads {threads}: expected --vec native (DummyVecEnv steps its envs one by one), "
                f"got --vec {vec}"
            )
        cfg.pop("vec", None)
        cfg.pop("vec_threads", None)
        return
    cfg["vec"] = "native"
    cfg["vec_threads"] = threads if threads is not None else cfg.get("vec_threads", DEFAULT_VEC_THREADS)


def make_env(
    env_id: str,
    env_kwargs: dict,
    monitor_file: str | None = None,
    info_keywords: tuple | None = (),
    override_existing: bool = True,
    wrapper: str | None = None,
):
    """One monitored gymnasium env (``max_episode_steps`` in ``env_kwargs`` goes to ``gym.make``)
    inside a config's ``env_wrapper`` (:mod:`~cobot7_agents.wrappers`); ``info_keywords`` None:
    ``is_success`` where the env's task has a success test, else none."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    import cobot7_env.envs  # noqa: F401  (registers the IDs)

    env = gym.make(env_id, **env_kwargs)
    if monitor_file is not None:
        if info_keywords is None:
            info_keywords = ("is_success",) if has_success(env) else ()
        env = Monitor(env, monitor_file, info_keywords=info_keywords, override_existing=override_existing)
    return wrappers.wrap(env, wrapper)


def build_vec_env(cfg: dict, run_dir: Path | None, resume_steps: int | None = None, vec: str | None = None):
    """The DummyVecEnv (``vec="native"``: :class:`~cobot7_agents.nativevec.NativeVecEnv` on the
    config's ``vec_threads``) of a resolved config, with one monitor file per env under ``run_dir``
    and every reset seeded from (seed, rank, episode) (:class:`cobot7_agents.checkpoints.SeededResets`).
    ``vec`` None: the config's (:func:`apply_vec`), else dummy."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from .checkpoints import SeededResets

    n_envs, engines = int(cfg["n_envs"]), cfg.get("engines")
    vec = vec or cfg.get("vec", "dummy")
    check_vec(vec, engines)  # a resumed run's engines are its config's: before a monitor file is cut
    fns: list = []  # env factories, called with no argument
    for rank in range(n_envs):
        # a run across engines: rank r on engine r % k (cobot7_agents.engines)
        kwargs = cfg["env_kwargs"] if not engines else {**cfg["env_kwargs"], "plant": engines[rank % len(engines)]}
        monitor = None
        if run_dir is not None:
            monitor = run_dir / runs.MONITOR_DIR / f"{rank}"
            monitor.parent.mkdir(parents=True, exist_ok=True)
            path = Path(f"{monitor}.monitor.csv")
            if resume_steps is not None:
                curves.truncate_monitor(path, resume_steps // n_envs)
        append = resume_steps is not None and monitor is not None and Path(f"{monitor}.monitor.csv").exists()

        def fn(m=monitor, a=append, r=rank, kw=kwargs) -> SeededResets:  # the defaults bind this rank's values
            return SeededResets(
                make_env(cfg["env_id"], kw, None if m is None else str(m), None, not a, cfg.get("env_wrapper")),
                int(cfg.get("seed", 0)),
                r,
            )

        fns.append(fn)
    if vec == "native":
        from .nativevec import NativeVecEnv

        return NativeVecEnv(fns, num_threads=cfg.get("vec_threads", DEFAULT_VEC_THREADS))
    return DummyVecEnv(fns)


def normalize_kwargs(cfg: dict) -> dict | None:
    norm = cfg.get("normalize")
    if not norm:
        return None
    kwargs = {"norm_obs": True, "norm_reward": True} if norm is True else dict(norm)
    if cfg.get("replay_buffer_class") == "HerReplayBuffer":
        kwargs["norm_reward"] = False  # HER recomputes rewards from the env; they must stay raw
    return kwargs
