"""The ``splineopt`` command line (also ``python -m splineopt``).

::

    splineopt demo paper [--out DIR]                                   # the paper's section 4
    splineopt demo [--robot R] [--method M] [--margin X] [--out DIR]   # the obstacle-avoidance demo
    splineopt avoid|check --robot R --scene FILE --trajectory FILE ...  # on user files (cli_files.py)

``demo`` without a target runs :mod:`splineopt.demo.avoid` when that module is installed: its
``run(**options)`` is called with only the options given on the command line (``out`` included), so it keeps
its own defaults; lacking ``run``, its ``main(args)`` gets the parsed :class:`argparse.Namespace`.  The exit
status is 0 when the demo's result is ``ok``, 1 otherwise.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from . import __version__
from .errors import SplineoptError

__all__ = ["build_parser", "main"]

#: where the demos write unless --out says otherwise
DEFAULT_OUT = "splineopt-out"

#: the demo targets after ``splineopt demo``; none means the avoidance demo
DEMO_TARGETS = ("paper",)

_AVOID_MODULE = "splineopt.demo.avoid"
_AVOID_OPTIONS = ("robot", "method", "margin")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``splineopt`` command."""
    parser = argparse.ArgumentParser(
        prog="splineopt",
        description="Joint-space spline trajectories with constant-time local modification.",
    )
    parser.add_argument("--version", action="version", version=f"splineopt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    demo = sub.add_parser(
        "demo",
        help="run a demo",
        description="Without a target: the obstacle-avoidance demo (splineopt.demo.avoid). "
                    "'paper': reproduce the paper's section 4 (figures 1-6 and metrics tables).",
    )
    demo.add_argument("target", nargs="?", choices=DEMO_TARGETS, default=None,
                      help="'paper' for the paper's section-4 example; omit for the avoidance demo")
    demo.add_argument("--out", default=None, metavar="DIR",
                      help=f"output directory for figures and tables (default: ./{DEFAULT_OUT} for 'paper', "
                           "the avoidance demo's own default otherwise)")
    avoid = demo.add_argument_group("avoidance demo options (not for 'demo paper')")
    avoid.add_argument("--robot", default=None, metavar="R", help="robot model to use")
    avoid.add_argument("--method", default=None, metavar="M", help="modification method to use")
    avoid.add_argument("--margin", default=None, type=float, metavar="X",
                       help="safety margin to keep from the obstacles [m]")
    verbosity = demo.add_mutually_exclusive_group()
    verbosity.add_argument("-q", "--quiet", action="store_true", help="log warnings and errors only")
    verbosity.add_argument("-v", "--verbose", action="store_true", help="log debug messages too")
    from .cli_files import add_parsers  # avoid / check on user files

    add_parsers(sub)
    return parser


def _setup_logging(args: argparse.Namespace) -> None:
    level = logging.WARNING if args.quiet else logging.DEBUG if args.verbose else logging.INFO
    root = logging.getLogger()
    if not root.handlers:
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("splineopt").setLevel(level)


def _demo_paper(args: argparse.Namespace) -> int:
    from .demo import paper as demo_paper

    result = demo_paper.run(Path(args.out if args.out is not None else DEFAULT_OUT))
    for md in result.tables.values():
        print(md)
    print(f"wrote {len(result.files)} files into {result.out}:")
    for path in result.files:
        print(f"  {path}")
    return 0


def _demo_avoid(args: argparse.Namespace) -> int:
    if importlib.util.find_spec(_AVOID_MODULE) is None:
        print(f"splineopt demo: the obstacle-avoidance demo ({_AVOID_MODULE}) is not part of this "
              "installation; 'splineopt demo paper' reproduces the paper's example", file=sys.stderr)
        return 2
    module = importlib.import_module(_AVOID_MODULE)
    if hasattr(module, "run"):
        # only the options given on the command line: the demo keeps its own defaults (output folder too)
        options = {k: getattr(args, k) for k in _AVOID_OPTIONS if getattr(args, k) is not None}
        if args.out is not None:
            options["out"] = Path(args.out)
        status = module.run(**options)
    elif hasattr(module, "main"):
        status = module.main(args)
    else:
        print(f"splineopt demo: {_AVOID_MODULE} has neither run() nor main()", file=sys.stderr)
        return 2
    if isinstance(status, int):
        return status
    files = getattr(status, "files", None)
    if files:
        print(f"wrote {len(files)} files into {getattr(status, 'out', '')}:")
        for path in files:
            print(f"  {path}")
    ok = getattr(status, "ok", True)
    if not ok:
        print("splineopt demo: the avoided trajectory is not certified clear (see the report)",
              file=sys.stderr)
    return 0 if ok else 1


def _user_files(args: argparse.Namespace) -> int:
    from . import cli_files

    try:
        return cli_files.run_avoid(args) if args.command == "avoid" else cli_files.run_check(args)
    except (SplineoptError, OSError) as exc:  # a missing or malformed input: one line, no traceback
        print(f"splineopt {args.command}: error: {exc}", file=sys.stderr)
        return cli_files.EXIT_INPUT


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    _setup_logging(args)
    if args.command in ("avoid", "check"):
        return _user_files(args)
    if args.target == "paper":
        given = [f"--{k}" for k in _AVOID_OPTIONS if getattr(args, k) is not None]
        if given:
            parser.error(f"{', '.join(given)}: only for the avoidance demo, not for 'demo paper'")
    try:
        if args.target == "paper":
            return _demo_paper(args)
        return _demo_avoid(args)
    except SplineoptError as exc:
        print(f"splineopt: error: {exc}", file=sys.stderr)
        return 1
