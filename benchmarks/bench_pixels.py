"""Camera observations' speed (issue 28 item 2): env steps per second with pixels, per plant and mode.

    python benchmarks/bench_pixels.py [--steps 100] [--rounds 3] [--plants pybullet ideal mujoco]

Reach-v0 in torque mode (and task mode on PyBullet), ``obs_mode`` "state" (the baseline), "rgb",
"rgbd" and "state+rgb" with the scene camera at 84x84 and 128x128, on each plant; beside them
panda-gym's PandaReach-v3 under Gymnasium's ``AddRenderObservation`` (its rgb_array frame as the
observation) at the same sizes, where panda-gym is installed. Uniform random actions (seed 0),
resets included, wall time; every configuration runs ``--steps`` steps per round, in one order
that is reversed every other round, for ``--rounds`` rounds: medians. Then where the time of
Reach's torque step on PyBullet at 84x84 goes: the state step, the picture (TinyRenderer, timed
inside the same steps), the rest. Prints one JSON line per figure and a Markdown table; names the CPU.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import time

import gymnasium as gym
from bench_vecenv import cpu_name  # run as a script: benchmarks/ is on the path

import cobot7_env.envs  # noqa: F401  (registers the IDs)

ENV_ID = "cobot7/Reach-v0"
MODES = ("state", "rgb", "rgbd", "state+rgb")
SIZES = (84, 128)
PANDA = "PandaReach-v3"


def configs(plants) -> list[tuple[str, dict]]:
    """(label, how to make it) of every configuration, in the order of a forward round."""
    out = []
    for plant in plants:
        for mode in MODES:
            for size in SIZES if mode != "state" else (84,):
                label = f"{plant} torque {mode}" + ("" if mode == "state" else f" {size}")
                out.append((label, {"plant": plant, "control": "torque", "obs_mode": mode, "image_size": size}))
    if "pybullet" in plants:
        out.append(
            ("pybullet task rgb 84", {"plant": "pybullet", "control": "task", "obs_mode": "rgb", "image_size": 84})
        )
    if importlib.util.find_spec("panda_gym") is not None:
        out += [(f"panda-gym {PANDA} rgb {size}", {"panda": size}) for size in SIZES]
    return out


def make(how: dict) -> gym.Env:
    if "panda" in how:
        import panda_gym  # noqa: F401  (registers its IDs)
        from gymnasium.wrappers import AddRenderObservation

        size = how["panda"]
        env = gym.make(PANDA, render_mode="rgb_array", render_width=size, render_height=size)
        return AddRenderObservation(env, render_only=True)
    return gym.make(ENV_ID, **how)


def rate(env: gym.Env, steps: int, seed: int) -> float:
    """Env steps per second of ``steps`` uniform random actions, resets included."""
    env.action_space.seed(seed)
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t0)


def split(steps: int, rounds: int) -> dict:
    """Where Reach's torque step on PyBullet at 84x84 goes, ms a step, medians of ``rounds``
    interleaved rounds: the whole step, the state mode's step (physics, task, observation), and
    the picture (the renderer's ``camera_image``, timed inside the same steps)."""
    pixels = gym.make(ENV_ID, obs_mode="rgb", image_size=84)
    state = gym.make(ENV_ID)
    pixels.reset(seed=0)
    drawing = pixels.unwrapped._drawing
    renderer = drawing.renderer
    spent = [0.0]
    draw = renderer.camera_image

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return draw(*args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - t0

    renderer.camera_image = timed  # this env's renderer only
    step, state_step, picture = [], [], []
    for r in range(rounds):
        spent[0] = 0.0
        step.append(1e3 / rate(pixels, steps, r))
        picture.append(spent[0] / steps * 1e3)  # reset's pictures included, as in the step rate
        state_step.append(1e3 / rate(state, steps, r))
    pixels.close()
    state.close()
    out = {"step_ms": statistics.median(step), "state_step_ms": statistics.median(state_step),
           "picture_ms": statistics.median(picture)}  # fmt: skip
    out["rest_ms"] = out["step_ms"] - out["state_step_ms"] - out["picture_ms"]
    return {k: round(v, 3) for k, v in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--plants", nargs="+", default=["pybullet", "ideal", "mujoco"])
    args = parser.parse_args()
    rows = configs(args.plants)
    envs = {label: make(how) for label, how in rows}
    for env in envs.values():  # a renderer (MuJoCo's GL context) is built at the first reset: not timed
        env.reset(seed=0)
    rates: dict[str, list[float]] = {label: [] for label, _ in rows}
    for r in range(args.rounds):
        order = rows if r % 2 == 0 else rows[::-1]
        for label, _ in order:
            rates[label].append(rate(envs[label], args.steps, seed=r))
    for env in envs.values():
        env.close()
    median = {label: statistics.median(v) for label, v in rates.items()}
    machine = cpu_name()
    for label, value in median.items():
        print(json.dumps({"config": label, "steps_per_s": round(value, 1), "rounds": rates[label], "machine": machine}))
    panda = median.get(f"panda-gym {PANDA} rgb 84")
    print(f"\n{machine}; {args.rounds} rounds of {args.steps} steps, medians\n")
    print("| configuration | steps/s | x panda-gym 84x84 |")
    print("|---|---|---|")
    for label, value in median.items():
        ratio = f"{value / panda:.1f}" if panda else "-"
        print(f"| {label} | {value:.0f} | {ratio} |")
    # where the torque step at 84x84 goes: the state step, the picture, the rest
    parts = split(args.steps, args.rounds)
    print("\n" + json.dumps({"config": "pybullet torque rgb 84: where the time goes", **parts}))


if __name__ == "__main__":
    main()
