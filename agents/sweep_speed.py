"""Steps and wall seconds to a success rate, from a sweep row's checkpoint curve (issue 25 item 3:
"steps and wall seconds to 95 % success on Reach per algorithm, IQM over seeds").

A row's curve is the IQM over its seeds of each checkpoint's success rate, with its bootstrap interval
(:func:`cobot7_agents.sweep_stats.compute`). :func:`time_to_success` reads off it the first checkpoint
whose IQM reaches the threshold and the first whose interval's lower end does (the claim "at least
95 %" with its uncertainty), and each seed's own first checkpoint at it. Wall seconds are those steps
times the IQM over seeds of a cell's training seconds per step (its ``time.train_s`` over its steps:
the training's own time, without the checkpoint evaluations); a checkpoint is one point every
``checkpoint_freq`` steps, so the figures are upper bounds at that resolution.
"""

from __future__ import annotations

import numpy as np

from . import stats

THRESHOLD = 0.95


def _first(steps: list[int], values: list[float], threshold: float) -> int | None:
    return next((s for s, v in zip(steps, values) if v >= threshold), None)


def time_to_success(curve: dict, cells: list[dict], threshold: float = THRESHOLD) -> dict | None:
    """``{"threshold", "steps_iqm", "steps_low", "per_seed_steps", "seconds_per_step", "wall_s_iqm",
    "wall_s_low"}`` of a row (None where it has no checkpoint); a step a curve never reaches: None.
    ``cells``: the row's cells as :func:`~cobot7_agents.sweep_stats.load_cells` gives them, in the
    row's order."""
    steps = list(curve["steps"])
    if not steps:
        return None
    success = curve["success_rate"]
    per_seed = [
        _first(
            steps,
            [
                float(np.mean([e["success"] for e in c["checkpoints"][s].values()])) if s in c["checkpoints"] else -1.0
                for s in steps
            ],
            threshold,
        )
        for c in cells
    ]
    rates = [c["seconds_per_step"] for c in cells if c.get("seconds_per_step") is not None]
    per_step = stats.iqm(np.asarray(rates, float)) if rates else None
    at_iqm, at_low = _first(steps, success["iqm"], threshold), _first(steps, success["low"], threshold)

    def wall(at):
        return None if at is None or per_step is None else at * per_step

    return {
        "threshold": threshold,
        "steps_iqm": at_iqm,
        "steps_low": at_low,
        "per_seed_steps": per_seed,
        "seconds_per_step": per_step,
        "wall_s_iqm": wall(at_iqm),
        "wall_s_low": wall(at_low),
    }


def markdown(rows: list[dict], keys: list[str], key_text, headers: dict | None = None) -> str:
    """The table of rows with a curve: keys, policy, seeds, the steps and wall seconds at which the
    success rate's IQM and its interval's lower end first reach the threshold, each seed's steps;
    ``headers``: a key's column header where it is not the key."""
    have = [r for r in rows if r.get("to_success")]
    if not have:
        return ""
    pct = round(100 * have[0]["to_success"]["threshold"])

    def n(v, fmt="{:.0f}"):
        return "never" if v is None else fmt.format(v)

    head = [
        *((headers or {}).get(k, k) for k in keys),
        "policy",
        "seeds",
        f"steps to IQM >= {pct} %",
        f"steps to CI low >= {pct} %",
        "s per step (IQM)",
        "wall s (IQM)",
        "wall s (CI low)",
        "per seed",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in have:
        t = r["to_success"]
        lines.append(
            "| "
            + " | ".join(
                [key_text(k, r["key"][k]) for k in keys]
                + [str(r["key"].get("algo")), str(len(r["seeds"]))]
                + [
                    n(t["steps_iqm"]),
                    n(t["steps_low"]),
                    n(t["seconds_per_step"], "{:.2e}"),
                    n(t["wall_s_iqm"]),
                    n(t["wall_s_low"]),
                    ", ".join(n(s) for s in t["per_seed_steps"]),
                ]
            )
            + " |"
        )
    return (
        f"\nSteps to {pct} % success, from the checkpoint curves (a checkpoint every `checkpoint_freq` "
        "steps, so each figure is at that resolution; never: not within the run). Wall seconds: those "
        "steps times the IQM over seeds of the training seconds per step.\n\n" + "\n".join(lines) + "\n"
    )
