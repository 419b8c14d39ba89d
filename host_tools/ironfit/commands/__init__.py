"""The subcommands of `ironfit`. Adding one is one line in COMMANDS.

Each entry names a module ironfit.commands.<name> that provides:
  HELP: str                      one line for `ironfit --help`
  DESCRIPTION: str               the subcommand's --help text (optional)
  add_arguments(parser) -> None  its options (argparse)
  run(args) -> Outcome           does the work and returns data; never prints
The CLI (ironfit.cli) prints the Outcome and maps errors to exit codes.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

COMMANDS = (
    "fit",
    "synth",
    "info",
    "calibrate",
    "stream",
    "record",
    "upload",
    "verify",
    "sim",
    "plot",
    "export",
    "motioncal",
)


@dataclass(frozen=True)
class Outcome:
    """What a command produced: data for --json, a human summary, notes for stderr."""

    data: dict[str, Any]  # the --json object
    text: str = ""  # printed to stdout without --json
    exit_code: int = 0  # ironfit.errors.EXIT_*
    notes: list[str] = field(default_factory=list)  # status lines, printed to stderr


@dataclass(frozen=True)
class Command:
    name: str
    help: str
    description: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], Outcome]


def _command(name: str, module: ModuleType) -> Command:
    return Command(
        name=name.replace("_", "-"),
        help=module.HELP,
        description=getattr(module, "DESCRIPTION", module.HELP),
        add_arguments=module.add_arguments,
        run=module.run,
    )


def load() -> list[Command]:
    """Every registered command, in the order of COMMANDS."""
    return [_command(n, importlib.import_module(f"{__name__}.{n}")) for n in COMMANDS]
