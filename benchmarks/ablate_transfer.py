"""Why the transfer sweep's residual policies miss the nominal plant (issue 25): an ablation over the
plant's joint friction.

    python benchmarks/ablate_transfer.py --sweep runs/sweep_transfer --out docs/results/sweep_transfer/ablation

Every finished TrackLine-v0 residual cell of the sweep (its final ``model.zip`` and
``vecnormalize.pkl`` in the cell directory; the committed results hold no models, so this reads
the sweep's own directory) and the expert, on the ``--engine`` plant (the ideal one by default:
the per-engine tables show the four engines agree on these policies to two or three digits):

1. RMS position error against the viscous joint friction b of every joint, 0 .. 1.5 N m s/rad (the
   training range), without payload and with the mismatch's 2 kg. The nominal plant is b = 0,
   no payload; the mismatch is b = 1, 2 kg.
2. The mismatch (2 kg, b = 1) with one joint's friction at 0: which joint's missing friction the
   policy cannot stand.
3. The policy with its residual on joint 7 (then on joints 5-7) zeroed, nominal and mismatch: what
   the joints that 2 points at contribute.
4. Per joint, the friction over-compensation that cancels the computed torque's damping: the
   error dynamics of eq. (25) with a residual r = b_hat qd on a plant of friction b are
   e'' + Kd e' + Kp e = -M^-1 (b_hat - b) qd, so an over-compensation b_hat - b of Kd M_jj
   (M at the path's start) takes all of joint j's damping.

One episode per point: TrackLine starts identically every time and these plants add no noise, so
every reset seed gives the same episode (checked: the b = 0 and the mismatch points equal each
cell's 20-episode means in its result.json, printed as ``check``). Writes ``ablation.md`` and
``ablation.json`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # cobot7_agents is the checkout's agents/ (as the CLI imports it)

import yaml  # noqa: E402

from agents import bench as B  # noqa: E402
from agents import cell as C  # noqa: E402
from agents.config import MISMATCH  # noqa: E402
from agents.sweep_stats import residual_text  # noqa: E402
from cobot7_env.atomic import write_text  # noqa: E402
from cobot7_env.plants.base import plant_names  # noqa: E402

ENV_ID = "cobot7/TrackLine-v0"
FRICTIONS = (0.0, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 1.5)
PAYLOADS = (0.0, 2.0)
N_JOINTS = 7
#: The joints (0-based) whose residual part 3 zeroes: the last, the last three.
MASKS = ((6,), (4, 5, 6))


def cells(sweep: Path) -> list[Path]:
    out: list[Path] = []
    if not (sweep / "cells").is_dir():  # not a sweep's directory: main's one-line error
        return out
    for d in sorted((sweep / "cells").iterdir()):
        cfg = d / "config.yaml"
        if (d / "result.json").exists() and (d / "model.zip").exists() and cfg.exists():
            c = yaml.safe_load(cfg.read_text())
            if c["env_id"] == ENV_ID and c["env_kwargs"].get("control") == "residual":
                out.append(d)
    return out


def trained_on(cfg: dict) -> str:
    """A cell's training row: its engines, and its residual fraction where it is given per joint."""
    frac = cfg["env_kwargs"].get("residual_fraction")
    return "+".join(cfg["engines"]) + (f", residual {residual_text(frac)}" if isinstance(frac, list) else "")


def rms(cfg: dict | None, cell_dir: Path | None, kwargs: dict, mask: tuple[int, ...] = ()) -> float:
    """One episode's RMS position error (reset seed 1000) of the cell's final model with its residual
    on the joints of ``mask`` (0-based) zeroed, or the expert's."""
    if cfg is None:
        return B.episode_records(ENV_ID, kwargs, B.expert_predict, 1, 1000)[0]["pos_err_rms_m"]
    predict = C._predictor(cfg, cell_dir / "model.zip", cell_dir / "vecnormalize.pkl")

    def masked(obs):
        action = np.array(predict(obs), copy=True)
        action[..., list(mask)] = 0.0
        return action

    return B.episode_records(ENV_ID, kwargs, lambda env: masked, 1, 1000)[0]["pos_err_rms_m"]


def damping_margin(engine: str) -> list[float]:
    """Kd M_jj at the path's start, per joint (N m s/rad): the over-compensation that cancels it."""
    import gymnasium as gym

    from cobot7_env.model.dynamics import mass_matrix
    from cobot7_env.model.spec import SPEC

    env = gym.make(ENV_ID, plant=engine, control="residual")
    env.reset(seed=1000)
    arm = env.unwrapped.robot
    q, _ = arm.plant.state()
    out = (SPEC.kd * np.diag(mass_matrix(arm.model, q))).tolist()
    env.close()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sweep", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--engine", default="ideal", choices=plant_names())
    a = p.parse_args(argv)
    found = cells(a.sweep)
    if not found:
        p.error(f"--sweep: no finished {ENV_ID} residual cell with its model under {a.sweep / 'cells'}")
    rows = []
    for d in [None] + found:
        cfg = None if d is None else yaml.safe_load((d / "config.yaml").read_text())
        if d is None:
            row, base = {"policy": "expert", "trained on": "-"}, {"control": "residual", "plant": a.engine}
        else:  # the cell's own interface (its residual fraction), the plant set below
            row = {"policy": f"seed {cfg['seed']}", "trained on": trained_on(cfg)}
            base = {**{k: v for k, v in C.eval_env_kwargs(cfg).items() if k not in C.PLANT_KEYS}, "plant": a.engine}
        for pm in PAYLOADS:
            row[f"payload {pm:g}"] = [rms(cfg, d, {**base, "payload_mass": pm, "joint_friction": b}) for b in FRICTIONS]
        row["one joint without friction"] = [
            rms(
                cfg,
                d,
                {**base, "payload_mass": 2.0, "joint_friction": [0.0 if k == j else 1.0 for k in range(N_JOINTS)]},
            )
            for j in range(N_JOINTS)
        ]
        if d is not None:
            row["residual zeroed"] = [
                rms(cfg, d, {**base, **plant}, mask) for mask in MASKS for plant in ({}, MISMATCH)
            ]
            res = json.loads((d / "result.json").read_text())
            means = {(e["engine"], e["plant"]): e["mean"]["pos_err_rms_m"] for e in res.get("engines", [])}
            row["check"] = {
                "nominal": [row["payload 0"][0], means.get((a.engine, "nominal"))],
                "mismatch": [row["payload 2"][FRICTIONS.index(1.0)], means.get((a.engine, "mismatch"))],
            }
        rows.append(row)
        print(json.dumps(row), flush=True)
    margin = damping_margin(a.engine)
    write_text(
        a.out / "ablation.json",
        json.dumps(
            {"engine": a.engine, "frictions": FRICTIONS, "payloads": PAYLOADS, "kd_m_jj": margin, "rows": rows},
            indent=1,
        )
        + "\n",
    )
    write_text(a.out / "ablation.md", report(rows, margin, a.engine))
    print(report(rows, margin, a.engine))
    return 0


def _e(x) -> str:
    return f"{x:.2e}"


def table(title: str, rows: list[dict], key: str, columns: list[str], trained_on: bool = False) -> list[str]:
    """One Markdown table of ``row[key]`` per row, then the median of each training row's policies."""
    lead = ["policy"] + (["trained on"] if trained_on else [])
    lines = [title, "", "| " + " | ".join(lead + columns) + " |", "|---" * len(lead) + "|" + "---:|" * len(columns)]

    def line(first: str, row: dict, values) -> str:
        return "| " + " | ".join([first] + ([row["trained on"]] if trained_on else []) + list(map(_e, values))) + " |"

    lines += [
        line(r["policy"] + ("" if trained_on or r["policy"] == "expert" else f" ({r['trained on']})"), r, r[key])
        for r in rows
    ]
    for group in sorted({r["trained on"] for r in rows if r["policy"] != "expert"}):
        of = [r for r in rows if r["policy"] != "expert" and r["trained on"] == group]
        med = [statistics.median(r[key][i] for r in of) for i in range(len(columns))]
        lines.append(line(f"median of {len(of)}" + ("" if trained_on else f" ({group})"), of[0], med))
    return lines + [""]


def report(rows: list[dict], margin: list[float], engine: str) -> str:
    joints = [f"j = {j + 1}" for j in range(N_JOINTS)]
    lines = [
        f"RMS position error (m) of TrackLine-v0 on the {engine} plant, one episode a point (the episodes are "
        "identical: no start noise, no plant noise); policies: each finished residual SAC cell's final model, "
        "the median of each training row's, and the expert.",
        "",
    ]
    for pm in PAYLOADS:
        title = f"Payload {pm:g} kg, joint friction b (N m s/rad) on every joint:"
        lines += table(title, rows, f"payload {pm:g}", [f"b = {b:g}" for b in FRICTIONS], trained_on=True)
    lines += table(
        "The mismatch (2 kg, b = 1 N m s/rad) with joint j's friction at 0:", rows, "one joint without friction", joints
    )
    zeroed = [f"joints {'+'.join(str(j + 1) for j in m)} zeroed: {p}" for m in MASKS for p in ("nominal", "mismatch")]
    lines += table(
        "The policies with their residual on some joints zeroed (the expert's torque alone there), "
        "nominal plant / mismatch:",
        [r for r in rows if "residual zeroed" in r],
        "residual zeroed",
        zeroed,
    )
    lines += [
        "Kd M_jj at the path's start (N m s/rad): a friction over-compensation this large cancels joint j's "
        "computed-torque damping:",
        "",
        "| " + " | ".join(joints) + " |",
        "|" + "---:|" * N_JOINTS,
        "| " + " | ".join(f"{m:.3g}" for m in margin) + " |",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
