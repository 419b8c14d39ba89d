"""docs/CLI.md documents every option, kind and --json key of the board commands."""

from __future__ import annotations

import re

import pytest
from fakeboard import FakeBoard
from test_cli_doc import DOC, options_of, section

from ironfit import synth
from ironfit.commands import calibrate, stream

BOARD_COMMANDS = ["info", "calibrate", "stream", "record", "upload", "verify"]


@pytest.mark.parametrize("name", BOARD_COMMANDS)
def test_every_option_is_documented(name):
    text = section(name)
    for option in options_of(name):
        if option in ("--port", "--trace"):
            assert re.search(rf"`{option}[ `]", section_of("Talking to a board"))
        else:
            assert re.search(rf"`{re.escape(option)}[ `]", text), f"{name} {option} not in docs"


def section_of(title: str) -> str:
    text = DOC.read_text(encoding="utf-8")
    start = text.index(f"## {title}\n")
    return text[start : text.find("\n## ", start + 1)]


def test_stream_kinds_and_columns_are_documented():
    text = section("stream")
    for kind, columns in stream.COLUMNS.items():
        assert f"| `{kind}`" in text and f"`{','.join(columns)}`" in text


def test_verdict_limits_are_the_documented_ones():
    text = section("calibrate")
    assert f"residual_rms <= {100 * calibrate.GOOD_RESIDUAL:.0f} %" in text
    assert f"coverage >= {100 * calibrate.GOOD_COVERAGE:.0f} %" in text
    assert f"residual_rms <= {100 * calibrate.FAIR_RESIDUAL:.0f} %" in text
    assert f"coverage >= {100 * calibrate.FAIR_COVERAGE:.0f} %" in text
    low, high = calibrate.EARTH_FIELD_UT
    assert f"{low:.0f}..{high:.0f} uT" in text
    good = calibrate.GOOD_ERROR_DEG
    assert f'(`error_deg`, docs/MODELS.md "Predicted error") below {good:g} degree' in text
    assert f"the predicted error below {calibrate.ERROR_MAX_DEG:g} degrees" in text


def keys_in(text: str) -> set[str]:
    """Names in backticks, and quoted names (the keys of a documented JSON object)."""
    return set(re.findall(r"`([a-zA-Z_]+)`", text)) | set(re.findall(r'"([a-zA-Z_]+)"', text))


def test_json_keys_are_documented(cli, tmp_path):
    with FakeBoard(speed=20.0) as fake:
        info = cli("info", "--port", fake.port, "--json").json()
        cal = cli("calibrate", "--port", fake.port, "--samples", "200", "--json").json()
    documented = keys_in(section("info"))
    assert set(info) <= documented
    for nested in ("sensor", "mag", "accel", "cal_active"):
        assert set(info[nested]) <= documented, nested
    fit_keys = keys_in(section("fit").split("### The `--json` object", 1)[1])
    assert set(cal) <= fit_keys | keys_in(section("calibrate"))


def test_verify_and_upload_json_keys_are_documented(cli, tmp_path):
    synth.write(synth.generate(synth.SynthOptions(n=200)), tmp_path / "r.csv")
    (tmp_path / "fit.json").write_text(cli("fit", "r.csv", "--json").out)
    with FakeBoard() as fake:
        verify = cli("verify", "r.csv", "--port", fake.port, "--json").json()
        upload = cli("upload", "fit.json", "--port", fake.port, "--json").json()
    assert set(verify) | set(verify["checks"][0]) <= keys_in(section("verify"))
    assert set(upload) <= keys_in(section("upload"))
