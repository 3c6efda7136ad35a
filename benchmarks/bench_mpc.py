"""Benchmark of the MPC control step (not a test): milliseconds per ``act``.

    .venv/bin/python benchmarks/bench_mpc.py [--profile paper] [--games 5] [--json]

For each MPC controller: the median and 95th-percentile time of one ``act`` call,
the share spent inside the QP solver (the solver's own solve time) against the
controller's own work (lifting, linearising or local fits, condensing), and a game's
wall time. ``dkrc-mpc`` plans by iterative LQR (its "solver" is the planner); its model is timed
again with one QP per step (the real-time iteration, ``BilinearRTI``). That QP and
``dkrc-local-mpc``'s are timed twice: on the fast path (OSQP called directly) and in cvxpy
(Clarabel), the reference formulation.
"""

from __future__ import annotations

import dkrc_lib  # noqa: F401  (first: it pins the numeric libraries' paths before they load)

import argparse
import json
import time

import numpy as np

from dkrc_lib import registry
from dkrc_lib.profiles import profile_names
from dkrc_lib.control import policies
from dkrc_lib.evaluate import rollouts

MPC_CONTROLLERS = ["dkrc-faithful-mpc", "dkrc-state-kept-mpc", "dkrc-mpc", "dkrc-linear-mpc", "dkrc-local-mpc",
                   "el-mpc"]
ONE_QP = (("dkrc-mpc", "osqp"), ("dkrc-mpc", "cvxpy"), ("dkrc-local-mpc", "cvxpy"))
"""Controllers timed again with one QP per step, and its backend (dkrc-mpc: its model, planner "rti";
dkrc-local-mpc's own QP is the OSQP one, timed above)."""


def _one_qp(c, backend: str):
    """The same model planned with one QP per step, solved by ``backend``."""
    if isinstance(c, policies.BilinearRTI):
        return policies.BilinearRTI(c.model, c.horizon, c.cost.name, backend=backend)
    return policies.LocalMPC(c.local, c.horizon, c.cost.name, backend=backend)


def bench(name: str, profile: str, games: int, backend: str | None = None) -> dict:
    c = registry.load(name, profile, 0)
    if backend is not None:
        c = _one_qp(c, backend)
    per_step, solver, walls = [], [], []
    for seed in rollouts.random_starts(games, rollouts.EVAL_SEED):
        c.reset()
        start = time.perf_counter()
        tr = rollouts.rollout(c, seed=seed)
        walls.append(time.perf_counter() - start)
        per_step.append(tr.act_seconds)
        solver.append(np.array(c.mpc.solver_seconds))
    act = np.concatenate(per_step) * 1e3
    sol = np.concatenate(solver) * 1e3
    return {
        "controller": name, "backend": backend or "own", "horizon": c.mpc.horizon, "steps": int(act.size),
        "median_ms": float(np.median(act)), "p95_ms": float(np.percentile(act, 95)),
        "solver_median_ms": float(np.median(sol)), "outside_solver_median_ms": float(np.median(act - sol)),
        "game_wall_s": float(np.median(walls)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", choices=profile_names(), default="paper")
    parser.add_argument("--games", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.games < 1:
        parser.error("--games must be positive")
    rows = [bench(n, args.profile, args.games) for n in MPC_CONTROLLERS]
    rows += [bench(n, args.profile, args.games, b) for n, b in ONE_QP]
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(f"{'controller':20s} {'QP':6s} {'H':>3s} {'median ms':>10s} {'p95 ms':>8s} {'solver ms':>10s} {'other ms':>9s} {'game s':>7s}")
    for r in rows:
        print(f"{r['controller']:20s} {r['backend']:6s} {r['horizon']:3d} {r['median_ms']:10.2f} {r['p95_ms']:8.2f} "
              f"{r['solver_median_ms']:10.2f} {r['outside_solver_median_ms']:9.2f} {r['game_wall_s']:7.2f}")


if __name__ == "__main__":
    main()
