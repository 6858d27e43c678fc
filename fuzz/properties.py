"""A campaign of the suite's Hypothesis properties that fuzz Python entry points (issue 23, item 10):
the model-file loader (tests/model/test_params.py) and the env constructors' arguments
(tests/envs/test_arguments.py). Runs one property in rounds of ``--examples`` examples, each round
a fresh pytest process with its own ``--hypothesis-seed``, until ``--cpu-minutes`` of CPU are
spent; prints one line a round (examples, seconds, events) and a total. A failing round stops the
campaign with pytest's report (Hypothesis's shrunk example) and exit status 1.

    python fuzz/properties.py loader --cpu-minutes 30
    python fuzz/properties.py arguments --cpu-minutes 30
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import resource
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROPERTIES = {
    "loader": "tests/model/test_params.py::test_perturbed_numbers_load_exactly_or_raise_model_error",
    "arguments": "tests/envs/test_arguments.py::test_random_kwargs_give_a_clear_error_at_make_or_finite_episodes",
}


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("property", choices=sorted(PROPERTIES))
    parser.add_argument("--cpu-minutes", type=float, default=30.0)
    parser.add_argument("--examples", type=int, default=20_000, help="examples a round (default 20000)")
    parser.add_argument("--first-seed", type=int, default=1)
    args = parser.parse_args(argv)
    env = {**os.environ, "COBOT7_FUZZ_EXAMPLES": str(args.examples)}
    total, events, seed = 0, collections.Counter(), args.first_seed
    while _children_cpu() < args.cpu_minutes * 60:
        cmd = [sys.executable, "-m", "pytest", PROPERTIES[args.property], "-q", "-n", "0", "-p", "no:randomly",
               "-p", "no:cacheprovider", f"--hypothesis-seed={seed}", "--hypothesis-show-statistics"]
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
        out = proc.stdout + proc.stderr
        if proc.returncode != 0:
            print(out[-8000:])
            print(f"seed {seed}: FAILED (exit {proc.returncode})")
            return 1
        n = sum(int(k) for k in re.findall(r"- (\d+) passing(?: examples)?,", out))
        shares = {e: float(p) for p, e in re.findall(r"\* ([\d.]+)%, (.+)", out)}
        for e, p in shares.items():
            events[e] += p / 100 * n
        total += n
        print(f"seed {seed}: {n} examples; CPU {_children_cpu() / 60:.1f} min in all; "
              + ", ".join(f"{e} {p:.0f} %" for e, p in sorted(shares.items(), key=lambda kv: -kv[1])), flush=True)
        seed += 1
    print(f"{args.property}: {total} examples in {_children_cpu() / 60:.1f} CPU-minutes, no failure; events: "
          + ", ".join(f"{e} {c:.0f}" for e, c in events.most_common()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
