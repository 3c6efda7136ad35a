"""Sweeps over training seeds and settings, serially or as Ray tasks on a cluster.

A sweep evaluates one controller for every combination of its settings
(:data:`dkrc_lib.registry.SETTINGS`) and every training seed. Each combination is
one *task*: train (or load) the controller, then play the book's evaluation games
(the random starts of :data:`~dkrc_lib.evaluate.rollouts.EVAL_SEED`). A task works
in a data folder of its own and returns its result row and the bytes of the
artifacts it trained; the driver writes them, so the nodes of a cluster need to
share no filesystem. Artifacts the driver already has are sent to the task, which
then loads instead of training.

The serial engine runs the same task function in this process; with the Ray
engine every task is a Ray task of one CPU (torch on one thread), so the same
seeds give the same numbers on both engines.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import itertools
import json
import tempfile
import time
from pathlib import Path

from . import registry
from .artifacts import atomic_write_bytes, write_json
from .paths import data_dir, data_root, results_dir
from .profiles import get_profile
from .config import RunError, check_choice, check_int, check_seed
from .evaluate.rollouts import EVAL_SEED, evaluate
from .workers import init_ray

__all__ = ["ENGINES", "SweepError", "grid", "run_task", "run_sweep", "save_rows", "format_table"]

ENGINES = ("serial", "ray")


class SweepError(RunError):
    """A task failed on Ray (a cluster that cannot be reached is a :class:`~dkrc_lib.workers.EngineError`)."""


def grid(name: str, values: dict[str, list], profile: str = "paper") -> list[dict]:
    """Every combination of the settings' values, each checked for controller ``name`` before any work.

    ``values`` maps a setting to the list of its values, e.g. ``{"transitions": [250, 500]}``;
    no settings give one combination, the profile's defaults.
    """
    keys = list(values)
    for key in keys:
        if not isinstance(values[key], (list, tuple)) or not values[key]:
            raise ValueError(f"setting {key} needs a non-empty list of values, got {values[key]!r}")
    combos = [dict(zip(keys, combo)) for combo in itertools.product(*(values[k] for k in keys))]
    return [registry.check_settings(name, combo, profile) for combo in combos]


def _node_id() -> str:
    try:
        import ray

        if ray.is_initialized():
            return ray.get_runtime_context().get_node_id()
    except ImportError:  # pragma: no cover - ray is in the lock
        pass
    return "local"


def run_task(name: str, profile: str, seed: int, settings: dict, episodes: int,
             artifacts_in: dict[str, bytes] | None = None) -> tuple[dict, dict[str, bytes]]:
    """Train (or load) one controller and evaluate it on the book's evaluation games.

    Runs in a temporary data folder of its own: ``artifacts_in`` (relative path ->
    bytes) are written there first, so a model the driver has is loaded, not
    retrained. Returns the result row and the artifacts the task wrote that were
    not given (relative path -> bytes).
    """
    with tempfile.TemporaryDirectory(prefix="dkrc-task-") as tmp, data_root(tmp):
        for rel, blob in (artifacts_in or {}).items():
            atomic_write_bytes(Path(tmp) / rel, blob)
        start = time.perf_counter()
        controller = registry.load(name, profile, seed, settings)
        load_seconds = time.perf_counter() - start
        result = evaluate(controller, episodes, EVAL_SEED)
        written = {str(p.relative_to(tmp)): p.read_bytes() for p in sorted(Path(tmp).rglob("*")) if p.is_file()}
    artifacts_out = {rel: blob for rel, blob in written.items() if rel not in (artifacts_in or {})}
    row = {
        "controller": name,
        "seed": seed,
        "settings": dict(settings),
        "episodes": episodes,
        "mean_return": result["mean"],
        "ci95_return": result["ci95"],
        "success_rate": result["success_rate"],
        "train_samples": int(getattr(controller, "train_samples", 0)),
        "train_seconds": float(getattr(controller, "train_seconds", 0.0)),
        "load_seconds": load_seconds,
        "median_ms_per_step": result["median_ms"],
        "node_id": _node_id(),
    }
    return row, artifacts_out


def _artifacts_for(name: str, profile: str, seed: int, settings: dict) -> dict[str, bytes]:
    """The driver's artifacts of this (controller, seed, settings), relative to the data folder."""
    root = data_dir()
    return {str(p.relative_to(root)): p.read_bytes()
            for p in registry.controller_artifacts(name, profile, seed, settings) if p.exists()}


def run_sweep(name: str, profile: str, seeds, values: dict[str, list] | None = None, episodes: int | None = None,
              engine: str = "serial", address: str | None = None, echo=None) -> list[dict]:
    """Run a sweep and return its rows, one per (settings, seed), in grid order.

    Parameters
    ----------
    name
        A controller of :mod:`dkrc_lib.registry`.
    seeds
        Training seeds (non-negative integers).
    values
        The settings' values, ``{setting: [v1, v2, ...]}``.
    episodes
        Evaluation games per task (default: the profile's ``n_eval_episodes``).
    engine
        ``"serial"`` (in this process) or ``"ray"``: one Ray task per (settings, seed);
        ``address`` joins an existing cluster, else ``ray.init()`` (RAY_ADDRESS, or a
        local instance).
    echo
        Called with a line of progress as each task finishes (None: silent).

    Raises
    ------
    ValueError
        For an unknown controller, setting, engine, or a bad value, before any work.
    """
    prof = get_profile(profile)
    check_choice("engine", engine, ENGINES)
    if address is not None and engine != "ray":
        raise ValueError("--address needs --engine ray")
    seeds = [check_seed(s) for s in seeds]
    if not seeds:
        raise ValueError("a sweep needs at least one seed")
    episodes = prof.n_eval_episodes if episodes is None else check_int("episodes", episodes)
    combos = grid(name, values or {}, prof.name)
    jobs = [(settings, seed) for settings in combos for seed in seeds]
    inputs = [_artifacts_for(name, prof.name, seed, settings) for settings, seed in jobs]
    rows: list[dict | None] = [None] * len(jobs)

    def finish(i: int, row: dict, artifacts_out: dict[str, bytes]) -> None:
        for rel, blob in artifacts_out.items():
            target = data_dir() / rel
            if not target.exists():
                atomic_write_bytes(target, blob)
        rows[i] = row
        if echo:
            done = sum(r is not None for r in rows)
            echo(f"[{done}/{len(jobs)}] {name} seed {row['seed']} {row['settings'] or 'defaults'}: "
                 f"return {row['mean_return']:.1f}, success {100 * row['success_rate']:.0f}% "
                 f"(node {row['node_id'][:8]})")

    if engine == "serial":
        for i, ((settings, seed), blobs) in enumerate(zip(jobs, inputs)):
            finish(i, *run_task(name, prof.name, seed, settings, episodes, blobs))
        return rows  # type: ignore[return-value]

    import ray

    started_here = not ray.is_initialized()
    if started_here:
        init_ray(address)
    try:
        remote = ray.remote(num_cpus=1)(run_task)
        pending = {remote.remote(name, prof.name, seed, settings, episodes, blobs): i
                   for i, ((settings, seed), blobs) in enumerate(zip(jobs, inputs))}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            i = pending.pop(ready[0])
            try:
                result = ray.get(ready[0])
            except ray.exceptions.RayError as err:
                settings, seed = jobs[i]
                raise SweepError(f"the task {name} seed {seed} {settings or 'defaults'} failed: "
                                 f"{str(err).strip().splitlines()[-1]}") from None
            finish(i, *result)
    finally:
        if started_here:
            ray.shutdown()
    return rows  # type: ignore[return-value]


def save_rows(rows: list[dict], profile: str) -> Path:
    """Write a sweep's rows to ``data/results/<profile>/sweeps/<controller>-<hash>.json`` (atomically)."""
    if not rows:
        raise ValueError("no rows to save")
    body = json.dumps([{k: v for k, v in r.items() if k not in ("node_id", "train_seconds", "load_seconds",
                                                                "median_ms_per_step")} for r in rows],
                      sort_keys=True, default=str)
    name = f"{rows[0]['controller']}-{hashlib.sha256(body.encode()).hexdigest()[:10]}.json"
    payload = {"written": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
               "profile": get_profile(profile).name, "rows": rows}
    return write_json(results_dir(get_profile(profile).name) / "sweeps" / name, payload)


def format_table(rows: list[dict]) -> str:
    """The rows as a plain-text table."""
    head = ["controller", "seed", "settings", "mean return", "success", "train s", "node"]
    lines = [[r["controller"], str(r["seed"]), ",".join(f"{k}={v}" for k, v in r["settings"].items()) or "-",
              f"{r['mean_return']:.1f}", f"{100 * r['success_rate']:.0f}%", f"{r['train_seconds']:.1f}",
              r["node_id"][:12]] for r in rows]
    widths = [max(len(h), *(len(line[i]) for line in lines)) for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join([fmt.format(*head), fmt.format(*("-" * w for w in widths))] + [fmt.format(*ln) for ln in lines])
