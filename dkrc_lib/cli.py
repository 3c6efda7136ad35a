"""Command line: ``python -m dkrc_lib {chapters,run,build} ...``."""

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

    build = sub.add_parser("build", help="build the Jupyter Book strictly")
    build.add_argument("--book-dir", default=None)
    build.add_argument("--no-strict", action="store_true", help="do not turn warnings into errors")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from . import pipeline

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
        elif args.command == "build":
            index = pipeline.build_book(book_dir, strict=not args.no_strict)
            print(f"The book is at {index}")
    except (ValueError, FileNotFoundError, pipeline.ChapterFailed) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0
