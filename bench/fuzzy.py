"""Benchmark: scikit-fuzzy's ControlSystemSimulation.compute() against the compiled evaluator.

Both evaluate the pitch rule base (the default `[controller]` config) on the same random inputs,
uniform over 1.5 times each universe, so that 56 % of the pairs have an input outside it
(scikit-fuzzy clips them); one call per input, as the controller makes them at each tick.
Last line (issue 4, item 4):

    {"skfuzzy_us": ..., "compiled_us": ..., "speedup": ..., "max_abs_error": ...}

Targets: speedup >= 500, max_abs_error <= 1e-9.

    python bench/fuzzy.py [--n 10000] [--seed 1] [--axis pitch|yaw]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from tetherkite.mission.control_config import ControllerConfig
from tetherkite.mission.fuzzy import build_axis
from tetherkite.mission.fuzzy_compiled import CompiledFuzzy


def random_inputs(compiled: CompiledFuzzy, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Uniform over 1.5x each universe: about a third of each input lies outside."""
    rng = np.random.default_rng(seed)
    h1, h2 = 1.5 * compiled.u1[-1], 1.5 * compiled.u2[-1]
    return rng.uniform(-h1, h1, n), rng.uniform(-h2, h2, n)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--n", type=int, default=10_000, help="number of random inputs")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--axis", choices=("pitch", "yaw"), default="pitch")
    args = p.parse_args(argv)
    if args.n < 1:
        p.error(f"--n: expected >= 1, got {args.n}")

    cfg = ControllerConfig()
    axis = build_axis(args.axis, getattr(cfg, args.axis))
    compiled = CompiledFuzzy(axis)
    x1, x2 = random_inputs(compiled, args.n, args.seed)
    outside = np.mean((np.abs(x1) > compiled.u1[-1]) | (np.abs(x2) > compiled.u2[-1]))

    sim = axis.simulation()
    ref = np.empty(args.n)
    t0 = time.perf_counter()
    for k in range(args.n):
        sim.input["input1"] = x1[k]
        sim.input["input2"] = x2[k]
        sim.compute()
        ref[k] = sim.output["output"]
    t_sk = (time.perf_counter() - t0) / args.n

    got = np.empty(args.n)
    t0 = time.perf_counter()
    for k in range(args.n):
        got[k] = compiled.evaluate(x1[k], x2[k])
    t_c = (time.perf_counter() - t0) / args.n

    t0 = time.perf_counter()
    batch = compiled.evaluate_batch(x1, x2)
    t_b = (time.perf_counter() - t0) / args.n

    err = float(np.max(np.abs(got - ref)))
    err_batch = float(np.max(np.abs(batch - ref)))
    print(
        f"{args.axis}: {args.n} inputs ({100 * outside:.0f} % outside the universes); "
        f"batch path {t_b * 1e6:.1f} us/input, max error {err_batch:.2e}",
        file=sys.stderr,
    )
    print(
        json.dumps(
            {
                "skfuzzy_us": round(t_sk * 1e6, 2),
                "compiled_us": round(t_c * 1e6, 2),
                "speedup": round(t_sk / t_c, 1),
                "max_abs_error": err,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
