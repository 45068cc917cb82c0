"""The ``tactile-glances`` command line.

Each subcommand lives in ``core/commands/<name>.py`` and exposes
``HELP: str``, ``add_arguments(parser)`` and ``main(args) -> int``. Those
modules import heavy dependencies (trimesh, mujoco via ``sim``) inside
``main`` only, so ``--help`` stays fast. User mistakes raise
:class:`core.errors.TactileGlancesError` and are printed as one line.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import signal
import sys
from collections.abc import Iterator, Sequence
from typing import NoReturn

from core import __version__
from core.errors import TactileGlancesError, Terminated
from core.signals import handling

COMMANDS = ("objects", "hypotheses", "run", "compare", "sweep", "report", "prior")


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (the usage is one ``--help`` away)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="tactile-glances",
        description="Active shape completion with tactile glances: ideal voxel ray cast "
        "and a physical MuJoCo fingertip.",
    )
    parser.add_argument("--version", action="version", version=f"tactile-glances {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"core.commands.{name}")
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_main=module.main)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    # what was typed, for a command that must tell an option given at its default value
    # from one not given (sweep --config: the command line wins, whatever its value)
    args._argv = argv
    if not getattr(args, "_main", None):
        parser.print_help()
        return 2
    try:
        with terminated_as_interrupt():
            return int(args._main(args) or 0)
    except TactileGlancesError as exc:
        print(f"tactile-glances {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        how = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
        kept = (
            "what was finished is kept (the shards made, the checkpoint after the last step) "
            "and the same command resumes"
            if args.command == "prior"
            else "finished results are kept, and an unfinished run its touches so far "
            "(touches.csv; progress.json says where)"
        )
        print(f"tactile-glances {args.command}: {how}; {kept}", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130


@contextlib.contextmanager
def terminated_as_interrupt() -> Iterator[None]:
    """While the block runs, SIGTERM (a scheduler ending the job, ``kill``) raises
    :class:`~core.errors.Terminated`, handled as Ctrl-C is; the handler before is restored
    afterwards (:func:`core.signals.handling`)."""

    def stop(signum: int, frame: object) -> None:
        raise Terminated

    with handling({signal.SIGTERM: stop}):
        yield


if __name__ == "__main__":
    sys.exit(main())
