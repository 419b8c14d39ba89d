"""Shared fixtures: the CLI as a user runs it, the seed recording, the C core."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from ironfit import core

REPO = Path(__file__).resolve().parents[2]
SEED = REPO.parent / "shared" / "data" / "lsm303d-seed-3000.csv"
IRONFIT = Path(sys.executable).with_name("ironfit")  # the venv's console script


@pytest.fixture(scope="session")
def seed_path() -> Path:
    if not SEED.is_file():
        pytest.skip(f"seed recording {SEED} not present")
    return SEED


@pytest.fixture(scope="session")
def core_lib() -> None:
    """The C core must be built; `make test-python` builds it and sets IRONFIT_REQUIRE_CORE."""
    path = core.library_path()
    if not path.is_file():
        if os.environ.get("IRONFIT_REQUIRE_CORE"):
            pytest.fail(f"{path} missing: run `make core-lib`")
        pytest.skip(f"{path} missing: run `make core-lib` to test the C engine")
    core.library()


@pytest.fixture(scope="session")
def core_als_lib() -> None:
    """The core built with IFIT_ALS (`make core-lib` builds it beside the plain one)."""
    path = core.ALS_LIBRARY
    if not path.is_file():
        if os.environ.get("IRONFIT_REQUIRE_CORE"):
            pytest.fail(f"{path} missing: run `make core-lib`")
        pytest.skip(f"{path} missing: run `make core-lib` to test the C core's ALS")
    core.library(als=True)


class CliRun:
    def __init__(self, proc: subprocess.CompletedProcess) -> None:
        self.code = proc.returncode
        self.out = proc.stdout
        self.err = proc.stderr

    def json(self) -> Any:
        # parse_constant rejects NaN/Infinity: the CLI must never print them.
        def no_constants(name: str) -> None:
            raise AssertionError(f"non-JSON number {name} in output")

        return json.loads(self.out, parse_constant=no_constants)


@pytest.fixture
def cli(tmp_path: Path):
    """Run `ironfit ARGS...` in a subprocess, in tmp_path, as a user would."""

    def run(*args: str, env: dict[str, str] | None = None) -> CliRun:
        proc = subprocess.run(
            [str(IRONFIT), *map(str, args)],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=120,
            env={**os.environ, **(env or {})},
        )
        return CliRun(proc)

    return run
