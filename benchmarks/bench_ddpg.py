"""Time one DDPG environment step (one update each) on the pendulum and the lander.

    .venv/bin/python benchmarks/bench_ddpg.py --steps 4000

Trains the paper's DDPG (``learn.ddpg.train_ddpg``, 400-300 networks, mini-batches of 64) for
``--steps`` steps, of which the first 1,000 are random and make no update, and prints the
wall time per update step. With ``--slow`` it also times the same run with subnormal floats
kept (``torch.set_flush_denormal(False)`` after ``use_fast_cpu``), the setting before the
book flushed them. One run of ``--steps 4000 --slow`` on the 2-core development machine:
pendulum 5.4 ms per update step flushed and 6.5 ms kept; lander 4.8 and 7.3 ms (before fused
Adam, the pendulum's step took 7.3 ms). Two runs each of ``--steps 4000`` on 2026-12-17, before
and after the update ran on the networks' own tensors with torch's functional Adam (the same
numbers): pendulum 4.06 and 4.11 ms before, 3.31 and 3.56 after; lander 4.00 and 3.87 before,
3.29 and 3.58 after.
"""

from __future__ import annotations

import dkrc_lib  # noqa: F401  (first: it pins the numeric libraries' paths before they load)

import argparse
import json
import time

import torch

from dkrc_lib.learn import nets
from dkrc_lib.learn.ddpg import DDPGConfig, LanderDDPGConfig, train_ddpg


def bench(cls, steps: int, flush: bool = True) -> float:
    """Milliseconds per update step of a ``steps``-step run."""
    cfg = cls(total_steps=steps, eval_every=steps)
    real = nets.use_fast_cpu

    def keep_subnormals():
        real()
        torch.set_flush_denormal(False)

    if not flush:
        nets.use_fast_cpu = keep_subnormals
        import dkrc_lib.learn.ddpg as ddpg

        ddpg.use_fast_cpu = keep_subnormals
    try:
        start = time.perf_counter()
        train_ddpg(cfg, 0)
        return (time.perf_counter() - start) / max(steps - cfg.learning_starts, 1) * 1e3
    finally:
        import dkrc_lib.learn.ddpg as ddpg

        nets.use_fast_cpu = ddpg.use_fast_cpu = real


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000, help="environment steps per run (> 1000)")
    parser.add_argument("--slow", action="store_true", help="also time the run with subnormals kept")
    args = parser.parse_args(argv)
    if args.steps <= 1000:
        parser.error("--steps must be above the 1,000 random steps")
    out = {}
    for name, cls in (("pendulum", DDPGConfig), ("lander", LanderDDPGConfig)):
        out[name] = {"ms per update step": round(bench(cls, args.steps), 2)}
        if args.slow:
            out[name]["subnormals kept"] = round(bench(cls, args.steps, flush=False), 2)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
