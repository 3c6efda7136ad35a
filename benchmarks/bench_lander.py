"""Time lander-dkrc-mpc's MPC step (and the lander's other controllers) on development games.

    .venv/bin/python benchmarks/bench_lander.py --profile paper --games 5

Plays ``--games`` games from the development starts (``random_starts(games, 0)``, never the
book's evaluation games) and prints, per controller, the median and 95th percentile of the time
of one ``act`` call, and for the MPCs the share of steps whose QP needed OSQP (the rest were
solved by the unconstrained minimiser) and the solver's share of the step. The issue's target:
lander-dkrc-mpc's median <= 5 ms per step on this 2-core machine.
"""

from __future__ import annotations

import dkrc_lib  # noqa: F401  (first: it pins the numeric libraries' paths before they load)

import argparse
import json

import numpy as np

from dkrc_lib import registry
from dkrc_lib.profiles import profile_names
from dkrc_lib.evaluate.rollouts import random_starts, rollout

CONTROLLERS = ["lander-dkrc-mpc", "lander-dkrc-faithful-mpc", "lander-heuristic"]
TARGET_MS = 5.0


def bench(name: str, profile: str, games: int, seed: int = 0) -> dict:
    c = registry.load(name, profile, seed)
    runs = [rollout(c, seed=s, system="lander") for s in random_starts(games, 0)]
    ms = np.concatenate([g.act_seconds for g in runs]) * 1e3
    row = {"controller": name, "games": games, "steps": int(ms.size), "median_ms": float(np.median(ms)),
           "p95_ms": float(np.percentile(ms, 95)), "landed": float(np.mean([g.landed for g in runs]))}
    mpc = getattr(c, "mpc", None)
    if mpc is not None and mpc.solves:
        row["qp_share"] = mpc.qp_solves / mpc.solves
        row["solver_share"] = float(np.sum(mpc.solver_seconds) / np.sum(mpc.total_seconds))
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", choices=profile_names(), default="paper")
    parser.add_argument("--games", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    rows = [bench(n, args.profile, args.games, args.seed) for n in CONTROLLERS]
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        for r in rows:
            extra = (f", QP by OSQP {r['qp_share']:.0%} of steps, solver {r['solver_share']:.0%} of the time"
                     if "qp_share" in r else "")
            print(f"{r['controller']:26s} {r['median_ms']:6.2f} ms median, {r['p95_ms']:6.2f} ms p95"
                  f" over {r['steps']} steps{extra}")
        best = rows[0]
        verdict = "met" if best["median_ms"] <= TARGET_MS else "missed"
        print(f"target: lander-dkrc-mpc median <= {TARGET_MS} ms per step: {verdict} ({best['median_ms']:.2f} ms)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
