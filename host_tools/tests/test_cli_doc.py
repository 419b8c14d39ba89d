"""docs/CLI.md documents every option of fit, synth, sim and motioncal, and every key of
`fit --json`."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from ironfit import cli, synth

DOC = Path(__file__).resolve().parents[2] / "docs" / "CLI.md"


def section(name: str) -> str:
    text = DOC.read_text(encoding="utf-8")
    start = text.index(f"## ironfit {name}\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def options_of(name: str) -> list[str]:
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return [
        opt
        for action in sub.choices[name]._actions
        for opt in action.option_strings
        if (opt.startswith("--") and opt != "--help") or opt == "-n"
    ]


@pytest.mark.parametrize("name", ["fit", "synth", "sim", "motioncal"])
def test_every_option_is_documented(name):
    text = section(name)
    for option in options_of(name):
        assert re.search(rf"`{re.escape(option)}[ `]", text), f"{option} not in docs/CLI.md"


def test_every_json_key_of_fit_is_documented(cli, tmp_path):
    synth.write(synth.generate(synth.SynthOptions(n=100)), tmp_path / "r.csv")
    keys = set(cli("fit", "r.csv", "--json").json())
    table = section("fit").split("### The `--json` object", 1)[1]
    documented = set()
    for cell in re.findall(r"^\| ([^|]+) \|", table, flags=re.M):
        documented |= set(re.findall(r"`([a-zA-Z_]+)`", cell))
    assert keys <= documented
