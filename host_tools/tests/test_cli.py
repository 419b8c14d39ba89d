"""`ironfit` run as a user runs it: exit codes, --json objects, messages, help."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ironfit import commands, metrics, synth
from ironfit.status import Status

FIT_KEYS = {"status", "message", "model", "A_inv", "b", "field", "n", "residual_rms", "coverage"}


def write_csv(path: Path, rows: np.ndarray, header: str = "mx,my,mz") -> Path:
    lines = [header, *(",".join(str(int(v)) for v in row) for row in rows)]
    path.write_text("\n".join(lines) + "\n")
    return path


def assert_zeros(obj: dict) -> None:
    assert obj["A_inv"] == [[0.0] * 3] * 3 and obj["b"] == [0.0] * 3
    assert obj["field"] == obj["residual_rms"] == obj["coverage"] == 0.0


# ---- help -----------------------------------------------------------------------------


def test_help_lists_every_registered_command(cli):
    run = cli("--help")
    assert run.code == 0
    for name in commands.COMMANDS:
        assert name in run.out


@pytest.mark.parametrize("name", commands.COMMANDS)
def test_every_command_has_complete_help(cli, name):
    run = cli(name, "--help")
    assert run.code == 0 and "usage: ironfit" in run.out
    assert run.out.count("--") >= 2  # options are described


def test_fit_help_names_every_option(cli):
    out = cli("fit", "--help").out
    for option in ("--columns", "--scale", "--model", "--engine", "--json", "auto", "planar"):
        assert option in out


def test_no_command_and_unknown_options_are_usage_errors(cli):
    assert cli().code == 2
    run = cli("fit", "x.csv", "--model", "cube")
    assert run.code == 2 and "invalid choice" in run.err
    assert cli("--version").out.startswith("ironfit ")


# ---- synth then fit ----------------------------------------------------------------------


def test_synth_then_fit_recovers_the_truth(cli, tmp_path):
    run = cli(
        "synth",
        "rec.csv",
        "-n",
        "1500",
        "--max-ratio",
        "2.5",
        "--max-hard-iron",
        "15000",
        "--field",
        "5000",
        "--seed",
        "3",
    )
    assert run.code == 0 and run.out == ""  # status to stderr only
    assert "wrote rec.csv" in run.err
    truth = json.loads((tmp_path / "rec.truth.json").read_text())
    fit = cli("fit", "rec.csv", "--json")
    assert fit.code == 0
    obj = fit.json()
    assert FIT_KEYS <= set(obj)
    assert obj["status"] == "ok" and obj["model"] == "full" and obj["n"] == 1500
    assert np.linalg.norm(np.array(obj["b"]) - truth["b"]) < 0.002 * truth["field"]
    assert obj["field"] == pytest.approx(truth["radius"], rel=0.002)
    sym = np.array(truth["A_inv_symmetric"])
    assert np.linalg.norm(np.array(obj["A_inv"]) - sym) < 0.005 * np.linalg.norm(sym)


@pytest.mark.usefixtures("core_als_lib")
def test_fit_als_is_the_megas_fit_with_either_engine(cli, tmp_path):
    # 3 % noise: the correction moves A_inv well beyond float32's reach
    cli("synth", "rec.csv", "-n", "1500", "--noise", "0.03", "--seed", "5")
    # `full` by name: the plain fit (auto has a correction of its own, docs/MODELS.md)
    plain = cli("fit", "rec.csv", "--model", "full", "--json").json()
    runs = {e: cli("fit", "rec.csv", "--als", "--engine", e, "--json") for e in ("numpy", "c")}
    assert all(r.code == 0 for r in runs.values()), [r.err for r in runs.values()]
    host, board = (runs[e].json() for e in ("numpy", "c"))
    assert host["als"] is True and plain["als"] is False and host["model"] == board["model"]
    assert host["model"] == plain["model"] == "full"

    def rel(a: dict, b: dict) -> float:
        diff = np.linalg.norm(np.subtract(a["A_inv"], b["A_inv"]))
        return float(diff / np.linalg.norm(b["A_inv"]))

    assert rel(board, host) < 1e-4  # the float32 core against the float64 ALS
    assert rel(host, plain) > 1e-3  # and the correction was applied
    scaled = cli("fit", "rec.csv", "--als", "--scale", "0.08", "--json").json()
    assert scaled["field"] == pytest.approx(host["field"] * 0.08, rel=1e-12)
    assert np.allclose(np.multiply(scaled["A_inv"], 0.08), host["A_inv"], rtol=1e-12)
    assert "numpy engine with ALS, 1500 samples" in cli("fit", "rec.csv", "--als").out


@pytest.mark.usefixtures("core_lib", "core_als_lib")
def test_fit_gate_keeps_the_spikes_out_as_the_board_does(cli, tmp_path):
    # 1 % of the samples carry a spike of 1..3 x the field (the e2e spike recording)
    truth = cli("synth", "spiky.csv", "-n", "3000", "--seed", "25", "--outliers", "0.01",
                "--json").json()

    def error_deg(obj: dict) -> float:
        return metrics.worst_direction_error_deg(
            np.array(obj["A_inv"]), np.array(obj["b"]), np.array(truth["A"]),
            np.array(truth["b"]))

    every = cli("fit", "spiky.csv", "--model", "full", "--json").json()
    assert "gate" not in every
    runs = {
        (engine, als): cli("fit", "spiky.csv", "--model", "full", "--gate", "--engine", engine,
                           *(("--als",) if als else ()), "--json")
        for engine in ("numpy", "c") for als in (False, True)
    }
    assert all(r.code == 0 for r in runs.values()), [r.err for r in runs.values()]
    for run in runs.values():
        obj = run.json()
        gate = obj["gate"]
        assert gate["dropped"] == 64 and gate["gated"] >= 15  # of 30 spikes
        assert gate["taken"] == obj["n"] == 3000 - 64 - gate["gated"]
        assert error_deg(obj) < 0.2
    assert error_deg(every) > 10 * error_deg(runs["numpy", False].json())
    text = cli("fit", "spiky.csv", "--gate").out
    assert "spikes kept out, the warm-up's 64 first samples dropped" in text


def test_synth_json_is_the_truth(cli, tmp_path):
    run = cli("synth", "r.csv", "-n", "20", "--json", "--hard-iron", "1,2,3")
    obj = run.json()
    assert run.code == 0 and obj["status"] == "ok" and obj["b"] == [1.0, 2.0, 3.0]
    assert obj == {**json.loads((tmp_path / "r.truth.json").read_text()), **obj}


def test_human_summary(cli, tmp_path):
    cli("synth", "rec.csv", "-n", "300")
    run = cli("fit", "rec.csv", "--model", "sphere")
    assert run.code == 0
    assert run.out.startswith("ok: model sphere")
    for word in ("b     =", "field =", "A_inv =", "residual_rms", "coverage"):
        assert word in run.out


def test_seed_recording_through_the_cli(cli, seed_path):
    run = cli(
        "fit", seed_path, "--columns", "6,7,8", "--scale", "0.080", "--model", "full", "--json"
    )
    obj = run.json()
    assert run.code == 0 and obj["status"] == "ok"
    assert obj["b"] == pytest.approx([80.51340236, 37.08931099, 105.6731885], rel=1e-5)
    assert obj["A_inv"][0][0] == pytest.approx(2.06423128e-03, rel=1e-6)
    default = cli("fit", seed_path, "--scale", "0.080", "--model", "full", "--json").json()
    assert default["b"] == obj["b"]  # 9 columns: 6,7,8 by default


# ---- failures: each code through the CLI --------------------------------------------------


def needle(n: int) -> np.ndarray:
    opts = synth.SynthOptions(n=n, axes=(25, 1, 1), rotation="none", noise=0.001, field=3000)
    return synth.generate(opts).mag


CASES = {
    "too_few": (lambda: synth.generate(synth.SynthOptions(n=19)).mag, "full"),
    "all_alike": (lambda: np.tile([120, -40, 300], (50, 1)), "auto"),
    "collinear": (lambda: np.outer(np.arange(-25, 25), [100, 30, -7]), "auto"),
    "coplanar": (lambda: synth.generate(synth.SynthOptions(n=200, coverage="yaw")).mag, "full"),
    "not_ellipsoid": (lambda: needle(2000), "axis"),
}


@pytest.mark.parametrize("code", sorted(CASES))
def test_fit_failures_give_their_code(cli, tmp_path, code):
    make, model = CASES[code]
    path = write_csv(tmp_path / "bad.csv", make())
    run = cli("fit", path.name, "--model", model, "--json")
    obj = run.json()  # asserts: no NaN or Infinity anywhere
    assert run.code == 1
    assert obj["status"] == code
    assert obj["message"] == Status[code.upper()].message
    assert FIT_KEYS <= set(obj)
    assert_zeros(obj)
    plain = cli("fit", path.name, "--model", model)
    assert plain.code == 1 and plain.out.startswith(code) and code in plain.err


@pytest.mark.parametrize(
    ("content", "args", "where"),
    [
        ("mx,my,mz\n1,2,3\n4,5\n", (), "bad.csv:3: expected 3 values, found 2"),
        ("1,2,3\n4,x,6\n", (), "bad.csv:2: column 1: 'x', not a number"),
        ("1,2,3,4\n", (), "--columns"),
        ("1,2,3\n", ("--columns", "0,1,7"), "index 7 out of range"),
        ("1,2,3\n", ("--scale", "-2"), "--scale"),
        ("1,2.5,3\n", ("--engine", "c"), "bad.csv:1: the C engine needs integer int16"),
        ("1,2.5,3\n", ("--als",), "bad.csv:1: --als (exact moment sums) needs integer int16"),
        ("1,2.5,3\n", ("--gate",), "bad.csv:1: --gate (the board's engine) needs integer int16"),
    ],
)
def test_bad_input_is_exit_2_with_the_line(cli, tmp_path, content, args, where):
    (tmp_path / "bad.csv").write_text(content)
    run = cli("fit", "bad.csv", *args, "--json")
    obj = run.json()
    assert run.code == 2
    assert obj["status"] == "bad_input" and where in obj["message"]
    assert FIT_KEYS <= set(obj) and obj["n"] == 0
    assert_zeros(obj)
    plain = cli("fit", "bad.csv", *args)
    assert plain.code == 2 and where in plain.err and "Traceback" not in plain.err


def test_missing_file(cli):
    run = cli("fit", "absent.csv")
    assert run.code == 2 and "absent.csv: no such file" in run.err


def test_missing_core_library_names_make_core_lib(cli, tmp_path):
    write_csv(tmp_path / "r.csv", synth.generate(synth.SynthOptions(n=50)).mag)
    run = cli("fit", "r.csv", "--engine", "c", "--json", env={"IRONFIT_CORE_LIB": "/no/lib.so"})
    assert run.code == 2
    obj = run.json()
    assert obj["status"] == "no_engine" and "make core-lib" in obj["message"]


@pytest.mark.parametrize(
    ("args", "where"),
    [
        (("--max-ratio", "0.5"), "max_ratio"),
        (("--axes", "1,2"), "expected 3 numbers"),
        (("--coverage", "cube"), "invalid choice"),
        (("-n", "0"), "n must be at least 1"),
        (("--soft-iron", "0,0,0,0,0,0,0,0,0"), "invertible"),
    ],
)
def test_synth_bad_options(cli, tmp_path, args, where):
    run = cli("synth", "x.csv", *args)
    assert run.code == 2 and where in run.err and "Traceback" not in run.err
    assert not (tmp_path / "x.csv").exists()


def test_synth_unwritable_path(cli):
    run = cli("synth", "no/such/dir/x.csv", "-n", "5")
    assert run.code == 2 and "cannot write" in run.err
