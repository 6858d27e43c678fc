"""``cobot7 bc``: behaviour cloning of the paper's controller into a stable-baselines3 SAC policy.

Plain torch on SB3's own networks (the ``imitation`` library is not needed, and its pins lag behind
gymnasium 1.x): the expert (:class:`cobot7_env.envs.expert.Expert`) is recorded, or read from an
``.npz`` of :func:`cobot7_env.envs.expert.record_expert_episodes`; the observations are normalised with
their dataset statistics (saved as a ``VecNormalize`` file, so the clone loads and evaluates exactly
like a trained agent); and the deterministic action of a SAC actor, ``tanh(mu(obs))``, is regressed
on the expert's action (mean squared error, Adam). The result is a full SAC model (``model.zip``:
``SAC.load`` works, and ``cobot7 train --algo sac --init-actor <run>/model.zip`` starts SAC from the
clone) plus the policy alone (``policy.zip``, ``SACPolicy.load``).

Recording with DART-style noise (Laskey et al., 2017, "DART: Noise injection for robust imitation
learning"): the env executes the expert's action plus Gaussian noise whose std rises linearly from 0
(first episode) to ``noise_std`` (last), while the label stays the clean expert action. On the
paper's fixed paths every clean episode is the same, so without noise the data would be one
trajectory, and the clone would never see how to recover from its own errors.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from cobot7_env.errors import Cobot7ValueError

from . import config as cfgmod
from . import locking, runs
from .bcdata import check_fits, load_npz, save_data
from .wrappers import check_observation


def collect(env_id: str, env_kwargs: dict, episodes: int, seed: int = 0, noise_std: float = 0.0, log=print) -> dict:
    """Expert transitions with DART noise: ``observations`` (N, d) or {key: (N, d)}, ``actions``
    (N, a) (clean labels), ``episode_starts`` (N,), and per episode ``returns``,
    ``noise_std``, ``max_position_error_m`` (of the executed, noisy episode)."""
    from cobot7_env.envs.expert import Expert

    from .vecenv import make_env

    env = make_env(env_id, env_kwargs)
    expert = Expert(env)
    rng = np.random.default_rng(seed)
    obs_log, act_log, starts, returns, sigmas, max_err = [], [], [], [], [], []
    try:
        for ep in range(episodes):
            sigma = noise_std * ep / max(1, episodes - 1)
            obs, info = env.reset(seed=seed + ep)
            done, ret, first, err = False, 0.0, True, info["position_error_m"]
            while not done:
                action, _ = expert.predict(obs)
                obs_log.append(obs)
                act_log.append(action)
                starts.append(first)
                executed = (
                    np.clip(action + sigma * rng.standard_normal(action.shape), -1.0, 1.0) if sigma > 0 else action
                )
                obs, reward, terminated, truncated, info = env.step(executed.astype(np.float32))
                ret, first, done = ret + reward, False, terminated or truncated
                err = max(err, info["position_error_m"])
            returns.append(ret)
            sigmas.append(sigma)
            max_err.append(err)
    finally:
        env.close()
    observations: dict | np.ndarray
    if isinstance(obs_log[0], dict):
        observations = {k: np.stack([o[k] for o in obs_log]).astype(np.float32) for k in obs_log[0]}
    else:
        observations = np.asarray(obs_log, np.float32)
    log(f"recorded {episodes} expert episodes ({len(act_log)} steps) on {env_id}, DART noise up to {noise_std:g}")
    return {
        "observations": observations,
        "actions": np.asarray(act_log, np.float32),
        "episode_starts": np.asarray(starts, bool),
        "returns": np.asarray(returns),
        "noise_std": np.asarray(sigmas),
        "max_position_error_m": np.asarray(max_err),
    }


def _n(observations) -> int:
    return len(next(iter(observations.values()))) if isinstance(observations, dict) else len(observations)


def _take(observations, idx):
    return {k: v[idx] for k, v in observations.items()} if isinstance(observations, dict) else observations[idx]


def fit(
    model,
    vecnorm,
    data: dict,
    epochs: int,
    batch_size: int,
    learning_rate: float,
    seed: int,
    val_fraction: float = 0.1,
    log=print,
) -> list[dict]:
    """Regress ``model.actor``'s deterministic action on the data's actions; returns the loss log."""
    import torch

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    obs = vecnorm.normalize_obs(data["observations"])
    target = torch.as_tensor(np.clip(data["actions"], -1.0, 1.0))
    n = _n(obs)
    perm = rng.permutation(n)
    n_val = int(round(val_fraction * n)) if n >= 20 else 0
    val_idx, train_idx = perm[:n_val], perm[n_val:]

    def tensor(idx):
        sub = _take(obs, idx)
        if isinstance(sub, dict):
            return {k: torch.as_tensor(v) for k, v in sub.items()}
        return torch.as_tensor(sub)

    actor = model.actor
    optimizer = torch.optim.Adam(actor.parameters(), lr=learning_rate)
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=max(1, epochs))
    history = []
    val_obs = tensor(val_idx) if n_val else None
    for epoch in range(epochs):
        actor.train()
        order = rng.permutation(train_idx)
        total = 0.0
        for start in range(0, len(order), batch_size):
            idx = order[start : start + batch_size]
            loss = torch.mean((actor(tensor(idx), deterministic=True) - target[idx]) ** 2)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(idx)
        scheduler.step()
        row = {"epoch": epoch + 1, "train_mse": total / max(1, len(order))}
        if n_val:
            actor.eval()
            with torch.no_grad():
                row["val_mse"] = float(torch.mean((actor(val_obs, deterministic=True) - target[val_idx]) ** 2))
        history.append(row)
        if (epoch + 1) % max(1, epochs // 10) == 0 or epoch + 1 == epochs:
            log(
                f"epoch {epoch + 1}/{epochs}: train mse {row['train_mse']:.3e}"
                + (f", val mse {row['val_mse']:.3e}" if n_val else "")
            )
    actor.eval()
    return history


#: The keys of a BC config entry besides the shared ones (config.META_KEYS, config.NON_ALGO_KEYS).
BC_KEYS = ("episodes", "epochs", "noise_std", "batch_size", "learning_rate", "policy_kwargs", "data", "dataset")


def train_bc(
    env_id: str,
    control: str | None = None,
    seed: int = 0,
    out: str | Path | None = None,
    data: str | Path | None = None,
    episodes: int | None = None,
    epochs: int | None = None,
    noise_std: float | None = None,
    config: str | Path | None = None,
    hyperparams: dict | None = None,
    env_kwargs: dict | None = None,
    mismatch: bool = False,
    dataset_id: str | None = None,
    log=print,
) -> Path:
    """Clone the expert on ``env_id`` into a run directory (config.yaml, meta.json, model.zip,
    policy.zip, vecnormalize.pkl, expert_data.npz, bc_loss.csv, learning_curve.png); returns it."""
    import torch
    from stable_baselines3 import SAC

    from .vecenv import make_env

    torch.set_num_threads(1)
    if data and not Path(data).is_file():
        raise runs.missing_path("--data", data, "no such file (an .npz of record_expert_episodes)")
    if data and dataset_id:
        raise Cobot7ValueError(f"--dataset {dataset_id}: expected --data or --dataset, not both (--data {data})")
    minari_data = None
    if dataset_id:  # a Minari dataset of cobot7 dataset create (the datasets extra)
        minari_data, control, mismatch = _from_dataset(dataset_id, env_id, control, mismatch)
    source = data or dataset_id
    cfg = bc_config(
        env_id, control, seed, source, episodes, epochs, noise_std, config, hyperparams, env_kwargs, mismatch
    )
    if dataset_id:
        cfg.update(data=None, dataset=dataset_id)
    run_dir = Path(out) if out else runs.default_run_dir("bc", env_id, cfg["env_kwargs"]["control"], seed, mismatch)
    if (run_dir / runs.MODEL).exists():
        raise runs.occupied_path("--out", run_dir, "already holds a model; pass another --out")
    # a corrupt --data fails before anything is written
    dataset = load_npz(data) if data else minari_data
    locking.check_writable("--out", run_dir)
    runs.write_yaml(run_dir / runs.CONFIG, cfg)
    t0 = time.time()
    if dataset is not None:
        log(f"loaded {_n(dataset['observations'])} expert steps from {data or cfg['dataset']}")
    else:
        dataset = collect(env_id, cfg["env_kwargs"], int(cfg["episodes"]), seed, float(cfg["noise_std"]), log)
        save_data(run_dir / "expert_data.npz", dataset)
    env = make_env(env_id, cfg["env_kwargs"])
    if data:
        try:
            check_fits(data, dataset, env)
        except Cobot7ValueError:
            env.close()
            raise
    vecnorm = _dataset_vecnormalize(env, dataset["observations"])
    model = SAC(
        cfg["policy"],
        vecnorm,
        seed=seed,
        device="cpu",
        verbose=0,
        policy_kwargs=cfgmod.resolve_policy_kwargs(cfg),
        learning_starts=0,
        buffer_size=1,
    )
    history = fit(
        model,
        vecnorm,
        dataset,
        int(cfg["epochs"]),
        int(cfg.get("batch_size", 256)),
        float(cfg.get("learning_rate", 1e-3)),
        seed,
        log=log,
    )
    wall, n = time.time() - t0, _n(dataset["observations"])
    _save_bc(run_dir, model, vecnorm, history, cfg, n, wall)
    vecnorm.close()
    log(f"done: BC on {n} expert steps in {wall:.0f} s -> {run_dir}")
    return run_dir


def _from_dataset(dataset_id: str, env_id: str, control: str | None, mismatch: bool):
    """(data, control, mismatch) of a Minari dataset of ``cobot7 dataset create``: refused unless it
    was collected on ``env_id`` (and in ``control`` mode where given)."""
    from .datasets import bc_data, load

    ds = load(dataset_id)
    meta = ds.storage.metadata.get("cobot7", {})
    got = ds.env_spec.id if ds.env_spec else None
    if got != env_id:
        raise Cobot7ValueError(f"--dataset {dataset_id}: collected on {got}, expected --env {env_id}")
    own = meta.get("control") or (ds.env_spec.kwargs.get("control") if ds.env_spec else None)
    if control is not None and own is not None and control != own:
        raise Cobot7ValueError(f"--dataset {dataset_id}: collected in {own!r} mode, expected --control {control}")
    return bc_data(ds), control or own, bool(mismatch or meta.get("mismatch", False))


def bc_config(
    env_id: str,
    control: str | None,
    seed: int,
    data,
    episodes,
    epochs,
    noise_std,
    config,
    hyperparams: dict | None,
    env_kwargs: dict | None,
    mismatch: bool,
) -> dict:
    """The resolved and checked config of a BC run (what its config.yaml holds)."""
    extra_env = dict(cfgmod.MISMATCH) if mismatch else {}
    extra_env.update(env_kwargs or {})
    cfg = cfgmod.resolve("bc", env_id, control, config, hyperparams, extra_env)
    for key, value in (("episodes", episodes), ("epochs", epochs), ("noise_std", noise_std)):
        if value is not None:
            cfg[key] = value
    cfg.update(seed=int(seed), mismatch=bool(mismatch), command=" ".join(sys.argv), data=str(data) if data else None)
    unknown = sorted(set(cfg) - set(cfgmod.META_KEYS + cfgmod.NON_ALGO_KEYS + BC_KEYS))
    if unknown:
        raise Cobot7ValueError(
            f"{', '.join(map(repr, unknown))}: not a bc config key (config "
            f"{cfg['config_file']}, --hyperparams); expected one of {', '.join(BC_KEYS)}"
        )
    if cfg.get("env_wrapper") is not None:
        raise Cobot7ValueError(
            f"env_wrapper {cfg['env_wrapper']!r}: cobot7 bc clones the expert on the env's own "
            "observation; expected none"
        )
    check_observation(cfg)
    cfgmod.require(cfg, ("epochs",) + (() if data else ("episodes", "noise_std")))
    for key, what in (
        ("epochs", "a number of epochs"),
        ("episodes", "a number of episodes"),
        ("batch_size", "a batch size"),
    ):
        value = cfg.get(key)
        if (
            value is not None
            and not (key == "episodes" and data)
            and not (isinstance(value, int) and not isinstance(value, bool) and value > 0)
        ):
            raise Cobot7ValueError(f"--{key}: expected {what} > 0 (an integer), got {value!r}")
    noise = cfg.get("noise_std")
    if (
        noise is not None
        and not data
        and not (isinstance(noise, (int, float)) and not isinstance(noise, bool) and 0 <= noise < float("inf"))
    ):
        raise Cobot7ValueError(f"--noise-std: expected a standard deviation >= 0, got {noise!r}")
    cfgmod.resolve_policy_kwargs(cfg)
    return cfg


def _dataset_vecnormalize(env, observations):
    """A frozen VecNormalize (observations only) around ``env`` with the dataset's statistics."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    vecnorm = VecNormalize(DummyVecEnv([lambda: env]), norm_obs=True, norm_reward=False)
    if isinstance(observations, dict):
        for key in vecnorm.norm_obs_keys:
            vecnorm.obs_rms[key].update(observations[key])
    else:
        vecnorm.obs_rms.update(observations)
    vecnorm.training = False
    return vecnorm


def _save_bc(run_dir: Path, model, vecnorm, history: list[dict], cfg: dict, n: int, wall: float) -> None:
    """model.zip, policy.zip, vecnormalize.pkl, bc_loss.csv, learning_curve.png, meta.json."""
    with runs.atomic_path(run_dir / runs.MODEL) as tmp:
        model.save(tmp)
    with runs.atomic_path(run_dir / "policy.zip") as tmp:
        model.policy.save(tmp)
    with runs.atomic_path(run_dir / runs.VECNORMALIZE) as tmp:
        vecnorm.save(tmp)
    lines = ["epoch,train_mse,val_mse"] + [
        f"{h['epoch']},{h['train_mse']:.6e},{h.get('val_mse', float('nan')):.6e}" for h in history
    ]
    runs.write_text(run_dir / "bc_loss.csv", "\n".join(lines) + "\n")
    _plot_loss(run_dir, history)
    runs.write_json(
        run_dir / runs.META,
        {
            **runs.provenance(),
            "algo": "bc",
            "env_id": cfg["env_id"],
            "steps": n,
            "expert_steps": n,
            "epochs": int(cfg["epochs"]),
            "wall_time_s": wall,
            "finished": True,
            "machine": runs.machine(),
            "final_train_mse": history[-1]["train_mse"],
            "final_val_mse": history[-1].get("val_mse"),
            "created": runs.now(),
        },
    )


def _plot_loss(run_dir: Path, history: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.2))
    ep = [h["epoch"] for h in history]
    ax.semilogy(ep, [h["train_mse"] for h in history], label="train")
    if "val_mse" in history[0]:
        ax.semilogy(ep, [h["val_mse"] for h in history], label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("action MSE")
    ax.set_title(f"{run_dir.name}: behaviour cloning loss", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with runs.atomic_path(run_dir / "learning_curve.png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def load_policy(run_dir: str | Path, env=None):
    """(SAC model, VecNormalize or None) of a BC run directory (or any SAC run), through
    :mod:`cobot7_agents.loading`; ``env`` (default: one made from the run's config) is what the
    VecNormalize wraps."""
    from .loading import load_model, load_vecnormalize
    from .vecenv import make_env

    run_dir = Path(run_dir)
    model = load_model(run_dir / runs.MODEL, "sac", inference=True)
    stats = run_dir / runs.VECNORMALIZE
    vecnorm = None
    if stats.exists():
        if env is None:
            cfg = runs.read_run_config(run_dir, "run directory")
            env = make_env(cfg["env_id"], cfg["env_kwargs"])
        vecnorm = load_vecnormalize(stats, env)
    return model, vecnorm


__all__ = ["collect", "fit", "load_npz", "load_policy", "save_data", "train_bc"]
