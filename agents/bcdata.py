"""The expert data set of ``cobot7 bc`` as a file: :func:`save_data` writes it (atomically),
:func:`load_npz` reads it back (or an ``.npz`` of ``record_expert_episodes``) and :func:`check_fits`
checks it against the env it trains on, each refusing a truncated, garbled, pickled or foreign
file with one Cobot7ValueError naming ``--data`` (issue 23, item 2)."""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from cobot7_env.errors import Cobot7ValueError

from . import runs


def load_npz(path: str | Path) -> dict:
    """Observations and actions from an ``.npz`` of ``record_expert_episodes`` (or of ``save_data``);
    a Cobot7ValueError naming ``--data`` if the file is not one (truncated, garbled, pickled)."""
    try:
        return _load_npz(path)
    except (ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        if isinstance(exc, Cobot7ValueError):
            raise
        raise Cobot7ValueError(f"--data {path}: not a readable .npz ({type(exc).__name__}: {exc})") from None


def _load_npz(path: str | Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        keys = list(z.keys())
        if "observations" in keys:
            observations = z["observations"].astype(np.float32)
        else:
            observations = {k.split(".", 1)[1]: z[k].astype(np.float32) for k in keys if k.startswith("observations.")}
        missing = [k for k in ("actions", "episode_starts") if k not in keys] + (
            [] if len(observations) else ["observations"]
        )
        if missing:
            raise Cobot7ValueError(
                f"--data {path}: expected an expert recording (record_expert_episodes); "
                f"missing {', '.join(missing)} (has {', '.join(keys)})"
            )
        return {
            "observations": observations,
            "actions": z["actions"].astype(np.float32),
            "episode_starts": z["episode_starts"].astype(bool),
        }


def save_data(path: Path, data: dict) -> None:
    arrays = {k: v for k, v in data.items() if k != "observations"}
    if isinstance(data["observations"], dict):
        arrays.update({f"observations.{k}": v for k, v in data["observations"].items()})
    else:
        arrays["observations"] = data["observations"]
    with runs.atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def check_fits(path: str | Path, dataset: dict, env) -> None:
    """A Cobot7ValueError naming ``--data`` (``path``) if the data set's observations or actions
    do not have the shapes of ``env``'s spaces, or their lengths differ."""
    obs, space = dataset["observations"], env.observation_space
    if isinstance(obs, dict):
        spaces = getattr(space, "spaces", {})
        shapes = {k: (v.shape[1:], spaces[k].shape if k in spaces else None) for k, v in obs.items()}
    else:
        shapes = {"observations": (obs.shape[1:], space.shape)}
    shapes["actions"] = (dataset["actions"].shape[1:], env.action_space.shape)
    bad = [f"{k} of shape {tuple(got)}, the env's {want}" for k, (got, want) in shapes.items() if tuple(got) != want]
    lengths = {len(v) for v in (obs.values() if isinstance(obs, dict) else [obs])}
    lengths |= {len(dataset["actions"]), len(dataset["episode_starts"])}
    if len(lengths) > 1:
        bad.append(f"arrays of different lengths {sorted(lengths)}")
    if bad and path is not None:
        raise Cobot7ValueError(
            f"--data {path}: does not fit {env.spec.id if env.spec else 'the env'} ({'; '.join(bad)})"
        )
