"""Command line: ``python -m dkrc_lib {chapters,run,evaluate,sweep,ledger-check,build} ...``.

Every count and seed is checked before any work (:func:`dkrc_lib.config.check_count`), and the
commands that write into the data folder hold its lock (:mod:`dkrc_lib.datalock`) while they run.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import sys

from .profiles import profile_names
from .config import RunError, check_count, check_seed
from .workers import ENGINES

__all__ = ["main"]


def _param(text: str):
    """Parse ``NAME=VALUE``; VALUE is a Python literal when it parses as one."""
    name, sep, raw = text.partition("=")
    if not sep or not name.isidentifier():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        value = ast.literal_eval(raw)
    except (ValueError, SyntaxError):
        value = raw
    return name, value


def _checked(words: str, minimum: int, check):
    """An argparse type: an integer >= ``minimum`` (else "expected ``words``") that passes ``check``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum:
            raise argparse.ArgumentTypeError(f"expected {words}, got {text!r}") from None
        try:
            return check(value)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err).removeprefix("value ")) from None

    parse.__name__ = words  # argparse names the type in its messages
    return parse


_seed = _checked("a non-negative integer", 0, lambda v: check_seed(v, "value"))
_count = _checked("a positive integer", 1, lambda v: check_count("value", v))


def _evaluate(args) -> None:
    import json

    from . import registry
    from .evaluate import rollouts

    if args.name not in registry.names():
        raise ValueError(f"unknown controller {args.name!r}; choose from {', '.join(registry.names())}")
    seed = rollouts.EVAL_SEED if args.eval_seed is None else args.eval_seed
    system = registry.CONTROLLERS[args.name].system
    check_count("--episodes", args.episodes, item_bytes=rollouts.GAME_BYTES[system])  # before any training
    controller = registry.load(args.name, args.profile, args.train_seed)
    lander = system == "lander"  # its success: landed, at rest between the flags
    res = rollouts.evaluate(controller, args.episodes, seed, progress=not args.json, system=system)
    summary = {
        "controller": args.name, "profile": args.profile, "train_seed": args.train_seed,
        "episodes": args.episodes, "eval_seed": seed, "mean_return": res["mean"], "std_return": res["std"],
        "ci95_return": res["ci95"], "success_rate": res["success_rate"],
        "median_ms_per_step": res["median_ms"], "p95_ms_per_step": res["p95_ms"],
        "train_samples": getattr(controller, "train_samples", 0),
        "train_seconds": getattr(controller, "train_seconds", 0.0),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{args.name} ({args.profile}, train seed {args.train_seed}): {args.episodes} games from the starts of seed {seed}")
        print(f"  return       {res['mean']:.1f} +- {res['std']:.1f} (95% CI of the mean +- {res['ci95']:.1f})")
        print(f"  {'landed      ' if lander else 'success rate'} {100 * res['success_rate']:.0f}%")
        print(f"  controller   {res['median_ms']:.2f} ms per step (median), {res['p95_ms']:.2f} ms (95th percentile)")


def _setting(text: str):
    """Parse ``NAME=V1,V2,...`` (integers) for ``sweep --set``."""
    name, sep, raw = text.partition("=")
    if not sep or not name.isidentifier() or not raw:
        raise argparse.ArgumentTypeError(f"expected NAME=V1,V2,..., got {text!r}")
    try:
        values = [int(v) for v in raw.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"the values of {name} must be integers, got {raw!r}") from None
    return name, values


def _sweep(args) -> None:
    import json

    from . import sweep

    values = dict(args.set)
    check_count("--seeds (their number)", len(args.seeds), maximum=10_000)
    echo = (lambda line: print(line, file=sys.stderr, flush=True))
    rows = sweep.run_sweep(args.controller, args.profile, args.seeds, values, args.episodes, args.engine,
                           args.address, echo=echo)
    path = sweep.save_rows(rows, args.profile)
    if args.json:
        print(json.dumps(rows, indent=2, default=float))
    else:
        print(sweep.format_table(rows))
        print(f"rows saved to {path}")


def _controllers_text() -> str:
    """The controllers by system, for ``--help`` (imports the registry: only when help is asked)."""
    from . import registry

    lines = ["controllers (dkrc_lib.registry):"]
    for system in registry.SYSTEMS:
        lines.append(f"  {system}:")
        lines += [f"    {name:26s} {text}" for name, text in registry.describe().items()
                  if registry.CONTROLLERS[name].system == system]
    return "\n".join(lines)


def build_parser(with_controllers: bool = False) -> argparse.ArgumentParser:
    """The command line's parser; ``with_controllers``: the evaluate and sweep help lists the
    controllers by system."""
    parser = argparse.ArgumentParser(prog="python -m dkrc_lib", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    names = _controllers_text() if with_controllers else None
    raw = argparse.RawDescriptionHelpFormatter

    sub.add_parser("chapters", help="list the chapters in book order")

    run = sub.add_parser("run", help="execute chapters with papermill into the book")
    run.add_argument("chapters", nargs="*", metavar="CHAPTER", help="chapters to run (default: all)")
    run.add_argument("--profile", choices=profile_names(), default="paper",
                     help="the run profile: its scales and training seeds (dkrc_lib.profiles; default: paper)")
    run.add_argument("--seed", type=_seed, default=None,
                     help="the training seed shown in detail (default: the profile's first seed)")
    run.add_argument("--book-dir", default=None, help="book folder (default: book/)")
    run.add_argument("--force", action="store_true",
                     help="execute every chapter, also those whose inputs are unchanged since their last run")
    run.add_argument("--engine", choices=ENGINES, default=None,
                     help="where the trainings and games run: the local worker pool (default), serially, "
                          "or as Ray tasks")
    run.add_argument("--address", default=None,
                     help="address HOST:PORT of an existing Ray cluster (with --engine ray)")
    run.add_argument(
        "-p", "--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
        help="a chapter parameter (repeatable); an unknown name lists the chapter's parameters",
    )

    ev = sub.add_parser("evaluate", help="evaluate a controller on games from random starts", epilog=names,
                        formatter_class=raw)
    ev.add_argument("name", help="the controller's name (listed below)")
    ev.add_argument("--episodes", type=_count, default=100,
                    help="games to play, from random starts (default: 100; at most what fits in memory)")
    ev.add_argument("--eval-seed", type=_seed, default=None,
                    help="seed of the random starts (default: the book's evaluation seed)")
    ev.add_argument("--train-seed", type=_seed, default=0,
                    help="training seed of a learned controller (trained first if it is not on disk; default: 0)")
    ev.add_argument("--profile", choices=profile_names(), default="paper",
                    help="the run profile whose models are played (default: paper)")
    ev.add_argument("--json", action="store_true", help="print the summary as JSON")

    sw = sub.add_parser("sweep", help="evaluate a controller over training seeds and settings (serially or on Ray)",
                        epilog=names, formatter_class=raw)
    sw.add_argument("controller", help="the controller's name (listed below)")
    sw.add_argument("--profile", choices=profile_names(), default="paper",
                    help="the run profile whose scales the tasks train at (default: paper)")
    sw.add_argument("--seeds", type=_seed, nargs="+", required=True, metavar="S",
                    help="training seeds (at most 10,000 of them)")
    sw.add_argument("--set", type=_setting, action="append", default=[], metavar="NAME=V1,V2",
                    help="a setting and its values (repeatable): lift_dim, transitions, horizon, steps, "
                         "candidate (integers)")
    sw.add_argument("--episodes", type=_count, default=None,
                    help="evaluation games per task (default: the profile's)")
    sw.add_argument("--engine", choices=("serial", "ray"), default="serial",
                    help="serially in this process (default), or as Ray tasks")
    sw.add_argument("--address", default=None, help="address HOST:PORT of an existing Ray cluster")
    sw.add_argument("--json", action="store_true", help="print the rows as a JSON list (and nothing else) on stdout")

    check = sub.add_parser("ledger-check", help="compare the verdicts of two builds (e.g. on disjoint training seeds)")
    check.add_argument("profiles", nargs=2, metavar="PROFILE", choices=profile_names(),
                       help="the two builds' profiles, e.g. paper paper-alt-seeds")

    build = sub.add_parser("build", help="build the Jupyter Book strictly")
    build.add_argument("--book-dir", default=None, help="book folder (default: book/)")
    build.add_argument("--no-strict", action="store_true", help="do not turn warnings into errors")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(with_controllers=bool({"-h", "--help"} & set(argv))).parse_args(argv)
    from .book import kernel

    kernel.skip_unused_imports()  # before papermill, jupytext or the build load nbformat and jsonschema
    from . import artifacts
    from .artifacts import ArtifactError
    from .book import build as book_build
    from .book import execute, layout
    from .datalock import hold
    from .paths import data_dir

    book_dir = args.book_dir if getattr(args, "book_dir", None) else layout.BOOK_DIR
    writes = args.command in ("run", "evaluate", "sweep", "build")
    before = _kept(data_dir())
    try:
        with hold(data_dir(), "python -m dkrc_lib " + " ".join(argv)) if writes else contextlib.nullcontext():
            if writes:
                artifacts.remove_stale_temporaries(data_dir())  # a killed writer's half-written files
            return _command(args, book_dir)
    except (ValueError, FileNotFoundError, execute.ChapterFailed, book_build.BuildFailed, ArtifactError,
            RunError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        after = _kept(data_dir())
        print(f"\ninterrupted: the workers were stopped; {after[0] - before[0]} trained model(s) and "
              f"{after[1] - before[1]} result file(s) this command finished are kept in {data_dir()} (each "
              "written whole); run it again to go on from there", file=sys.stderr)
        return 130


def _kept(root) -> tuple[int, int]:
    """The trained models and result files in the data folder ``root``."""
    return (sum(1 for _ in (root / "artifacts").rglob("*.safetensors")),
            sum(1 for _ in (root / "results").rglob("*.json")))


def _command(args, book_dir) -> int:
    from .book import build as book_build
    from .book import execute, layout

    if args.command == "chapters":
        print("\n".join(layout.chapters()))
    elif args.command == "run":
        extra = dict(args.param)
        execute.run_chapters(args.chapters, args.profile, book_dir, seed=args.seed, extra=extra, force=args.force,
                             engine=args.engine, address=args.address)
    elif args.command == "evaluate":
        _evaluate(args)
    elif args.command == "sweep":
        _sweep(args)
    elif args.command == "ledger-check":
        from .book import ledger

        table = ledger.compare_builds(*args.profiles)
        print(table.to_string(index=False))
        flips = int((~table["agree"]).sum())
        print(f"{len(table)} verdicts compared: {flips} firm verdict(s) differ")
        return 1 if flips else 0
    elif args.command == "build":
        index = book_build.build_book(book_dir, strict=not args.no_strict)
        print(f"The book is at {index}")
    return 0
