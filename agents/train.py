"""``cobot7 train``: SAC, TD3 or PPO (stable-baselines3) on a cobot7 environment, into a run directory.

The hyperparameters come from ``agents/configs/<algo>_<task>.yaml`` (:mod:`agents.config`); the run
directory's layout is described in :mod:`agents.runs`. Checkpoints every ``checkpoint_freq`` env steps
hold the model, the replay buffer (off-policy) and the VecNormalize statistics, so ``resume=True``
continues from the newest one with the step counter, the optimiser state, the entropy coefficient, the
replay buffer and the normalisation intact, and an interruption costs at most one checkpoint
interval. The monitor files are cut back to the checkpoint's step, so the learning curve has no
duplicated stretch.

All training runs in this process (``DummyVecEnv``; ``torch.set_num_threads(1)``): the machine this
was made on has two cores, and the env steps are cheap next to the gradient updates.
"""
from __future__ import annotations

import platform
import shutil
import sys
import time
from pathlib import Path

from . import ALGOS
from . import config as cfgmod
from . import runs

OFF_POLICY = ("sac", "td3")


def algo_class(algo: str):
    import stable_baselines3 as sb3

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    return {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}[algo]


def default_run_dir(algo: str, env_id: str, control: str, seed: int, mismatch: bool,
                    root: str | Path = "runs") -> Path:
    name = env_id.split("/")[-1].split("-v")[0].lower()
    return Path(root) / f"{algo}_{name}_{control}{'_mismatch' if mismatch else ''}_s{seed}"


def make_env(env_id: str, env_kwargs: dict, monitor_file: str | None = None,
             info_keywords: tuple = (), override_existing: bool = True):
    """One monitored gymnasium env (``max_episode_steps`` in ``env_kwargs`` goes to ``gym.make``)."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    import cobot7_env.envs  # noqa: F401  (registers the IDs)

    env = gym.make(env_id, **env_kwargs)
    if monitor_file is not None:
        env = Monitor(env, monitor_file, info_keywords=info_keywords, override_existing=override_existing)
    return env


def build_vec_env(cfg: dict, run_dir: Path | None, resume_steps: int | None = None):
    """The DummyVecEnv of a resolved config, with one monitor file per env under ``run_dir``."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    n_envs = int(cfg["n_envs"])
    info_keywords = ("is_success",) if cfgmod.task_name(cfg["env_id"]) == "reach" else ()
    fns = []
    for rank in range(n_envs):
        monitor = None
        if run_dir is not None:
            monitor = run_dir / runs.MONITOR_DIR / f"{rank}"
            monitor.parent.mkdir(parents=True, exist_ok=True)
            path = Path(f"{monitor}.monitor.csv")
            if resume_steps is not None:
                runs.truncate_monitor(path, resume_steps // n_envs)
        append = resume_steps is not None and monitor is not None and Path(f"{monitor}.monitor.csv").exists()
        fns.append(lambda m=monitor, a=append: make_env(cfg["env_id"], cfg["env_kwargs"],
                                                        None if m is None else str(m), info_keywords,
                                                        override_existing=not a))
    return DummyVecEnv(fns)


def normalize_kwargs(cfg: dict) -> dict | None:
    norm = cfg.get("normalize")
    if not norm:
        return None
    kwargs = {"norm_obs": True, "norm_reward": True} if norm is True else dict(norm)
    if cfg.get("replay_buffer_class") == "HerReplayBuffer":
        kwargs["norm_reward"] = False  # HER recomputes rewards from the env; they must stay raw
    return kwargs


class CheckpointCallback:
    """Factory of the SB3 callback that writes atomic checkpoints, meta.json and the learning curve."""

    def __new__(cls, *args, **kwargs):
        from stable_baselines3.common.callbacks import BaseCallback

        class _Checkpoint(BaseCallback):
            def __init__(self, run_dir: Path, freq: int, wall_before: float, log):
                super().__init__()
                self.run_dir, self.freq, self.wall_before, self.log = run_dir, int(freq), wall_before, log
                self.t0 = time.time()
                self.next_at = None

            def _on_training_start(self) -> None:
                self.t0 = time.time()
                self.start_steps = self.model.num_timesteps
                self.next_at = (self.model.num_timesteps // self.freq + 1) * self.freq

            def wall(self) -> float:
                return self.wall_before + time.time() - self.t0

            def _on_step(self) -> bool:
                return True

            def _on_rollout_start(self) -> None:
                # Between rollouts the model has trained on everything it collected (and an
                # off-policy buffer holds every transition so far; in _on_step the current one is
                # not stored yet), so a checkpoint here resumes without a gap or a repeat.
                if self.model.num_timesteps >= self.next_at:
                    save_checkpoint(self.model, self.run_dir, self.wall())
                    self.next_at = (self.model.num_timesteps // self.freq + 1) * self.freq
                    fps = (self.model.num_timesteps - self.start_steps) / max(1e-9, time.time() - self.t0)
                    self.log(f"checkpoint at {self.model.num_timesteps} steps ({fps:.0f} steps/s) "
                             + summary_line(self.run_dir))

        return _Checkpoint(*args, **kwargs)


def summary_line(run_dir: Path, window: int = 20) -> str:
    import numpy as np

    steps, returns, success = runs.load_curve(run_dir)
    if len(returns) == 0:
        return "(no finished episode yet)"
    text = f"episodes {len(returns)}, return(last {window}) {np.mean(returns[-window:]):.2f}"
    if success is not None:
        text += f", success(last {window}) {np.mean(success[-window:]):.2f}"
    return text


def save_checkpoint(model, run_dir: Path, wall_time_s: float, keep: int = 2) -> dict:
    """Model, replay buffer (off-policy), VecNormalize; then ``latest.json``; keep the newest ``keep``."""
    steps = int(model.num_timesteps)
    files = runs.checkpoint_files(run_dir, steps)
    files["model"].parent.mkdir(parents=True, exist_ok=True)
    record = {"steps": steps, "wall_time_s": wall_time_s}
    with runs.atomic_path(files["model"]) as tmp:
        model.save(tmp)
    record["model"] = files["model"].name
    if hasattr(model, "replay_buffer") and model.replay_buffer is not None:
        with runs.atomic_path(files["replay_buffer"]) as tmp:
            model.save_replay_buffer(tmp)
        record["replay_buffer"] = files["replay_buffer"].name
    vecnorm = model.get_vec_normalize_env()
    if vecnorm is not None:
        with runs.atomic_path(files["vecnormalize"]) as tmp:
            vecnorm.save(tmp)
        record["vecnormalize"] = files["vecnormalize"].name
    runs.write_json(Path(run_dir) / runs.CHECKPOINTS / runs.LATEST, record)
    _prune_checkpoints(Path(run_dir) / runs.CHECKPOINTS, keep)
    _update_meta(run_dir, steps=steps, wall_time_s=wall_time_s)
    try:
        runs.plot_learning_curve(run_dir)
    except Exception as exc:  # a plot must never stop training
        print(f"learning curve not plotted: {exc}", file=sys.stderr)
    return record


def _prune_checkpoints(ck_dir: Path, keep: int) -> None:
    steps = sorted({int(p.name.split("_")[1].split(".")[0]) for p in ck_dir.glob("step_*.zip")})
    for s in steps[:-keep]:
        for p in ck_dir.glob(f"step_{s}.*"):
            p.unlink(missing_ok=True)


def _update_meta(run_dir: Path, **fields) -> dict:
    path = Path(run_dir) / "meta.json"
    meta = {}
    if path.exists():
        import json

        meta = json.loads(path.read_text())
    meta.update(fields)
    runs.write_json(path, meta)
    return meta


def load_run_config(run_dir: str | Path) -> dict:
    return runs.read_yaml(Path(run_dir) / "config.yaml")


def train(algo: str, env_id: str, control: str | None = None, steps: int | None = None, seed: int = 0,
          out: str | Path | None = None, resume: bool = False, tensorboard: bool = False,
          config: str | Path | None = None, hyperparams: dict | None = None,
          env_kwargs: dict | None = None, mismatch: bool = False, progress_bar: bool = True,
          checkpoint_freq: int | None = None, init_actor: str | Path | None = None,
          callbacks: list | None = None, log=print) -> Path:
    """Train (or resume) one run; returns its directory (see the module docstring).

    Args:
        algo: "sac", "td3" or "ppo".  env_id: a cobot7 ID.  control: overrides the config's mode.
        steps: total env steps (default: the config's ``n_timesteps``); on resume, the new total.
        out: run directory (default ``runs/<algo>_<task>_<control>[_mismatch]_s<seed>``).
        resume: continue from the newest checkpoint in ``out`` (its config.yaml wins).
        hyperparams, env_kwargs: merged over the config entry.  mismatch: train on config.MISMATCH.
        checkpoint_freq: env steps between checkpoints (default: the config's).
        init_actor: a model.zip (e.g. ``cobot7 bc``'s) whose actor weights start this run's actor.
        callbacks: extra SB3 callbacks (the tests use one to interrupt a run).
    """
    import torch

    torch.set_num_threads(1)
    cls = algo_class(algo)
    if init_actor and not Path(init_actor).is_file():
        raise FileNotFoundError(f"--init-actor {init_actor}: no such model file (a run's model.zip)")
    fresh_dir = False  # True when this call creates the run directory
    if resume and out is not None and (Path(out) / "config.yaml").exists():
        cfg = load_run_config(out)
        run_dir = Path(out)
        if cfg["algo"] != algo or cfg["env_id"] != env_id:
            raise ValueError(f"{run_dir} is a {cfg['algo']} run on {cfg['env_id']}, not {algo} on {env_id}")
        if steps is not None:
            cfg["n_timesteps"] = int(steps)
    else:
        extra_env = dict(cfgmod.MISMATCH) if mismatch else {}
        extra_env.update(env_kwargs or {})
        cfg = cfgmod.resolve(algo, env_id, control, config, hyperparams, extra_env)
        if steps is not None:
            cfg["n_timesteps"] = int(steps)
        if checkpoint_freq is not None:
            cfg["checkpoint_freq"] = int(checkpoint_freq)
        cfg["seed"] = int(seed)
        cfg["mismatch"] = bool(mismatch)
        run_dir = Path(out) if out else default_run_dir(algo, env_id, cfg["env_kwargs"]["control"], seed, mismatch)
        if (run_dir / "config.yaml").exists() and not resume:
            raise FileExistsError(f"{run_dir} already holds a run: pass --resume to continue it or "
                                  "another --out")
        fresh_dir = not run_dir.exists()
        run_dir.mkdir(parents=True, exist_ok=True)
        cfg["command"] = " ".join(sys.argv)
        if init_actor:
            cfg["init_actor"] = str(init_actor)
        runs.write_yaml(run_dir / "config.yaml", cfg)
        runs.write_json(run_dir / "meta.json", {
            **runs.provenance(), "algo": algo, "env_id": env_id, "steps": 0,
            "target_steps": cfg["n_timesteps"], "wall_time_s": 0.0, "finished": False,
            "machine": machine(), "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "segments": []})
    target = int(cfg["n_timesteps"])
    seed = int(cfg["seed"])
    ck = runs.latest_checkpoint(run_dir) if resume else None
    if ck is not None and ck["steps"] >= target and (run_dir / "model.zip").exists():
        log(f"{run_dir} already has {ck['steps']} >= {target} steps; nothing to do")
        return run_dir
    if ck is not None:
        _update_meta(run_dir, finished=False, target_steps=target)
    tb = str(run_dir / "tb") if tensorboard else None
    norm = normalize_kwargs(cfg)
    from stable_baselines3.common.vec_env import VecNormalize

    if ck is not None:
        env = build_vec_env(cfg, run_dir, resume_steps=ck["steps"])
        if norm is not None:
            env = VecNormalize.load(str(ck["vecnormalize"]), env)
            env.training = True
        model = cls.load(str(ck["model"]), env=env, device="cpu", tensorboard_log=tb)
        if algo in OFF_POLICY and "replay_buffer" in ck:
            model.load_replay_buffer(str(ck["replay_buffer"]))
        model.set_random_seed(seed + ck["steps"])  # new episodes after the checkpoint, reproducibly
        wall_before = ck["wall_time_s"]
        log(f"resuming {run_dir} from checkpoint at {ck['steps']} steps (target {target})")
    else:
        try:
            env = build_vec_env(cfg, run_dir)
            if norm is not None:
                env = VecNormalize(env, gamma=float(cfg.get("gamma", 0.99)), **norm)
            model = cls(cfg["policy"], env, seed=seed, device="cpu", verbose=0, tensorboard_log=tb,
                        **cfgmod.algo_kwargs(cfg, env))
            if init_actor:
                _init_actor(model, Path(init_actor), env)
        except BaseException:
            _discard_unstarted(run_dir, fresh_dir)
            raise
        wall_before = 0.0
        log(f"training {algo} on {env_id} ({cfg['env_kwargs']}) for {target} steps -> {run_dir}")
    from stable_baselines3.common.callbacks import CallbackList

    ckpt = CheckpointCallback(run_dir, int(cfg["checkpoint_freq"]), wall_before, log)
    start_steps = int(model.num_timesteps)
    remaining = target - start_steps
    t0 = time.time()
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, reset_num_timesteps=False, tb_log_name="run",
                        callback=CallbackList([ckpt] + list(callbacks or [])), progress_bar=progress_bar)
    finally:
        seg = {"start_step": start_steps, "end_step": int(model.num_timesteps), "wall_s": time.time() - t0}
        meta = _update_meta(run_dir)
        _update_meta(run_dir, segments=meta.get("segments", []) + [seg])
    wall = wall_before + time.time() - t0
    if model.num_timesteps > (ck["steps"] if ck else 0):
        save_checkpoint(model, run_dir, wall)  # so that a later --resume --steps M extends exactly
    with runs.atomic_path(run_dir / "model.zip") as tmp:
        model.save(tmp)
    vecnorm = model.get_vec_normalize_env()
    if vecnorm is not None:
        with runs.atomic_path(run_dir / "vecnormalize.pkl") as tmp:
            vecnorm.save(tmp)
    _update_meta(run_dir, steps=int(model.num_timesteps), wall_time_s=wall, finished=True,
                 finished_at=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
    runs.plot_learning_curve(run_dir)
    log(f"done: {model.num_timesteps} steps in {wall:.0f} s; " + summary_line(run_dir))
    env.close()
    return run_dir


def _discard_unstarted(run_dir: Path, fresh_dir: bool) -> None:
    """A run that failed before its first step leaves nothing behind (so the same --out works
    again): the directory if this call made it, else only the files it wrote there."""
    if fresh_dir:
        shutil.rmtree(run_dir, ignore_errors=True)
        return
    shutil.rmtree(run_dir / runs.MONITOR_DIR, ignore_errors=True)
    for name in ("config.yaml", "meta.json"):
        (run_dir / name).unlink(missing_ok=True)


def _init_actor(model, path: Path, env) -> None:
    """Start ``model``'s actor from the actor in ``path`` (same spaces and net_arch), and its
    VecNormalize observation statistics from the file beside it, if both normalise."""
    from stable_baselines3.common.vec_env import VecNormalize

    src = type(model).load(str(path), device="cpu")
    try:
        model.actor.load_state_dict(src.actor.state_dict())
    except RuntimeError as exc:  # torch's size-mismatch list: say which two policies differ
        raise ValueError(f"--init-actor {path}: its actor does not fit this run's policy (net_arch "
                         f"{src.policy_kwargs.get('net_arch')} vs {model.policy_kwargs.get('net_arch')}, "
                         f"features extractor {src.actor.features_extractor.__class__.__name__} vs "
                         f"{model.actor.features_extractor.__class__.__name__}); pass matching "
                         "--hyperparams policy_kwargs...") from exc
    if hasattr(model, "actor_target"):
        model.actor_target.load_state_dict(src.actor.state_dict())
    stats = path.parent / "vecnormalize.pkl"
    vecnorm = model.get_vec_normalize_env()
    if stats.exists() and vecnorm is not None:
        vecnorm.obs_rms = VecNormalize.load(str(stats), env.venv if isinstance(env, VecNormalize) else env).obs_rms


def machine() -> dict:
    import os

    info = {"node": platform.node(), "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(), "python": platform.python_version()}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        import stable_baselines3
        import torch

        info["torch"], info["sb3"] = torch.__version__, stable_baselines3.__version__
    except ImportError:  # pragma: no cover
        pass
    return info
