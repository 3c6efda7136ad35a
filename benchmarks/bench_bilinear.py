"""Time one gradient step of the bilinear lifted model's training (dkrc-mpc's model) at the paper's K.

    .venv/bin/python benchmarks/bench_bilinear.py --steps 300

Trains ``learn.bilinear.train_bilinear`` on the pendulum's 2,000 transitions (the paper's K; 80
training episodes of 20 steps, one 20-step window each per step) for ``--steps`` gradient steps
without early stopping, and prints the wall time per step, the data collection included (it is
about a second of a 300-step run). Each step lifts the training episodes, fits ``A, B, N`` by
least squares and rolls the multi-step loss out; the paper profile trains for up to 3,000.
Two runs each of ``--steps 300`` on 2026-12-20 (2-core AMD EPYC, the pinned numeric paths) before
and after each step lifted the episodes once and the loss's windows were gathered at once (the
same mathematics): 29.7 and 26.2 ms before, 17.0 and 15.9 after.
"""

from __future__ import annotations

import dkrc_lib  # noqa: F401  (first: it pins the numeric libraries' paths before they load)

import argparse
import json
import time

from dkrc_lib.learn.bilinear import BilinearConfig, train_bilinear


def bench(steps: int) -> float:
    """Milliseconds per gradient step of a ``steps``-step training (seed 0)."""
    cfg = BilinearConfig(steps=steps, early_stopping=False)
    start = time.perf_counter()
    train_bilinear(cfg, 0)
    return (time.perf_counter() - start) / steps * 1e3


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="gradient steps of the run (>= 1)")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error("--steps must be at least 1")
    print(json.dumps({"pendulum": {"ms per gradient step": round(bench(args.steps), 2)}}, indent=2))


if __name__ == "__main__":
    main()
