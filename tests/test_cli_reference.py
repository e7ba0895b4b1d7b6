"""docs/cli.md, the command line's reference, holds every command and every flag the parsers
accept: a flag added without its line there fails here."""

import argparse
from pathlib import Path

from jflex.cli import build_parser

REFERENCE = Path(__file__).resolve().parent.parent / "docs" / "cli.md"


def _commands():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, sub.choices


def test_every_command_and_flag_is_in_the_reference():
    text = REFERENCE.read_text()
    parser, commands = _commands()
    missing = [f"jflex {name}" for name in commands if f"jflex {name}" not in text]
    for name, p in commands.items():
        for action in p._actions:
            for flag in action.option_strings:
                if flag.startswith("--") and flag != "--help" and flag not in text:
                    missing.append(f"jflex {name} {flag}")
    missing += [f for a in parser._actions for f in a.option_strings
                if f.startswith("--") and f != "--help" and f not in text]
    assert not missing, missing
