"""Command line: ``python -m dkrc_lib {chapters,run,evaluate,build} ...``."""

from __future__ import annotations

import argparse
import ast
import sys

from .profiles import profile_names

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


def _nonneg_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {value}")
    return value


def _positive_int(text: str) -> int:
    value = _nonneg_int(text)
    if value == 0:
        raise argparse.ArgumentTypeError("expected a positive integer, got 0")
    return value


def _evaluate(args) -> None:
    import json

    from . import controllers, rollouts

    if args.name not in controllers.names():
        raise ValueError(f"unknown controller {args.name!r}; choose from {', '.join(controllers.names())}")
    seed = rollouts.EVAL_SEED if args.seed is None else args.seed
    controller = controllers.load(args.name, args.profile, args.train_seed)
    res = rollouts.evaluate(controller, args.episodes, seed, progress=not args.json)
    summary = {
        "controller": args.name, "profile": args.profile, "train_seed": args.train_seed,
        "episodes": args.episodes, "seed": seed, "mean_return": res["mean"], "std_return": res["std"],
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
        print(f"  success rate {100 * res['success_rate']:.0f}%")
        print(f"  controller   {res['median_ms']:.2f} ms per step (median), {res['p95_ms']:.2f} ms (95th percentile)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m dkrc_lib", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    sub.add_parser("chapters", help="list the chapters in book order")

    run = sub.add_parser("run", help="execute chapters with papermill into the book")
    run.add_argument("chapters", nargs="*", metavar="CHAPTER", help="chapters to run (default: all)")
    run.add_argument("--profile", choices=profile_names(), default="paper")
    run.add_argument("--seed", type=_nonneg_int, default=0)
    run.add_argument("--book-dir", default=None, help="book folder (default: book/)")
    run.add_argument(
        "-p", "--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
        help="extra notebook parameter (repeatable)",
    )

    ev = sub.add_parser("evaluate", help="evaluate a controller on games from random starts")
    ev.add_argument("name", help="controller name (see dkrc_lib.controllers)")
    ev.add_argument("--episodes", type=_positive_int, default=100)
    ev.add_argument("--seed", type=_nonneg_int, default=None, help="seed of the random starts (default: the book's evaluation seed)")
    ev.add_argument("--train-seed", type=_nonneg_int, default=0, help="training seed of a learned controller")
    ev.add_argument("--profile", choices=profile_names(), default="paper")
    ev.add_argument("--json", action="store_true", help="print the summary as JSON")

    build = sub.add_parser("build", help="build the Jupyter Book strictly")
    build.add_argument("--book-dir", default=None)
    build.add_argument("--no-strict", action="store_true", help="do not turn warnings into errors")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from . import pipeline
    from .artifacts import ArtifactError

    book_dir = args.book_dir if getattr(args, "book_dir", None) else pipeline.BOOK_DIR
    try:
        if args.command == "chapters":
            print("\n".join(pipeline.chapters()))
        elif args.command == "run":
            extra = dict(args.param)
            for reserved in ("profile", "seed"):
                if reserved in extra:
                    raise ValueError(f"set {reserved} with --{reserved}, not -p")
            pipeline.run_chapters(args.chapters, args.profile, book_dir, seed=args.seed, extra=extra)
        elif args.command == "evaluate":
            _evaluate(args)
        elif args.command == "build":
            index = pipeline.build_book(book_dir, strict=not args.no_strict)
            print(f"The book is at {index}")
    except (ValueError, FileNotFoundError, pipeline.ChapterFailed, ArtifactError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0
