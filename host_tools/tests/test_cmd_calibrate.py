"""`ironfit calibrate` against the fake board: collection, stop, result, verdict, saving."""

from __future__ import annotations

import argparse
import io
import json
import os
import re
import select
import subprocess
import time

import numpy as np
import pytest
from fakeboard import IRONFIT, FakeBoard, fitted_cal, interrupt, start_cli

from ironfit.commands import calibrate
from ironfit.commands.calibrate import BoardFit, judge, save_choice
from ironfit.device import Reply, parse_line
from ironfit.ports import Console
from ironfit.result import FitResult

FIT_KEYS = {
    "status", "message", "model", "engine", "A_inv", "b", "field", "n",
    "residual_rms", "coverage", "branch", "reason", "model_residuals",
}  # fmt: skip


def fast() -> FakeBoard:
    return FakeBoard(speed=20.0)  # 1000 samples a second of wall time


def test_calibrate_to_a_target_without_a_terminal_does_not_save(cli):
    with fast() as fake:
        run = cli("calibrate", "--port", fake.port, "--samples", "600", "--json")
        stored, active = fake.stored, fake.active
    assert run.code == 0, run.err
    d = run.json()
    assert FIT_KEYS <= set(d)
    assert d["status"] == "ok" and d["engine"] == "board" and d["n"] == 600
    assert d["model"] == "full" and d["verdict"] == "good" and d["saved"] is False
    assert d["field_uT"] == pytest.approx(48.0, rel=0.01) and d["fs"] == 2
    assert "cal start auto 600" in fake.commands and "cal save" not in fake.commands
    assert stored is None and active is not None  # in use, not stored
    assert np.allclose(d["A_inv"], np.reshape(active.a_inv, (3, 3)), rtol=1e-7)
    assert "not saved (use --save" in run.err and "collecting: turn the board" in run.err


def test_calibrate_text_summary_and_output_file(cli, tmp_path):
    with fast() as fake:
        run = cli("calibrate", "--port", fake.port, "--samples", "500", "--output", "r.json")
    assert run.code == 0, run.err
    assert run.out.startswith("ok: model full, solved on the board, 500 samples")
    # which 500 samples the fake serves depends on timing: the field is 6000 within noise
    field = re.search(r"field = ([0-9.]+)", run.out)
    assert field and float(field.group(1)) == pytest.approx(6000.0, rel=0.005), run.out
    assert "uT  (at +-2 gauss)" in run.out and "verdict: good" in run.out
    saved = json.loads((tmp_path / "r.json").read_text())
    assert FIT_KEYS <= set(saved) and saved["status"] == "ok"


def test_save_stores_it(cli):
    with fast() as fake:
        run = cli("calibrate", "--port", fake.port, "--samples", "400", "--save", "--json")
        stored = fake.stored
    assert run.code == 0, run.err
    assert run.json()["saved"] is True and run.json()["seq"] == 1
    assert stored is not None and stored.n == 400 and "saved to EEPROM, seq 1" in run.err


def test_save_over_a_stored_one_without_a_terminal(cli):
    with FakeBoard(speed=20.0, stored=fitted_cal(seq=4)) as fake:
        run = cli("calibrate", "--port", fake.port, "--samples", "400", "--save")
        stored = fake.stored
    assert run.code == 0 and stored is not None and stored.seq == 5 and stored.n == 400


def test_no_save_and_yes(cli):
    with fast() as fake:
        no = cli("calibrate", "--port", fake.port, "--samples", "300", "--no-save")
        assert fake.stored is None and "--no-save" in no.err
        yes = cli("calibrate", "--port", fake.port, "--samples", "300", "--yes")
        assert fake.stored is not None and yes.code == 0
    bad = cli("calibrate", "--port", "/dev/null", "--yes", "--no-save")
    assert bad.code == 2 and "contradict" in bad.err
    assert cli("calibrate", "--samples", "70000").code == 2


def test_ctrl_c_stops_and_solves(tmp_path):
    with fast() as fake:
        proc = start_cli("calibrate", "--port", fake.port, "--samples", "0", "--json", cwd=tmp_path)
        code, out, err = interrupt(proc, lambda: fake.collection is not None
                                   and len(fake.collection.samples) > 300)  # fmt: skip
    assert code == 0, err
    assert "cal start auto 0" in fake.commands and "cal stop" in fake.commands
    d = json.loads(out)
    assert d["status"] == "ok" and d["n"] > 300 and d["branch"] == "frobenius"
    assert "stopping: the board solves" in err


def test_progress_lines_are_shown_and_progress_restored(cli):
    with FakeBoard(speed=2.0) as fake:
        fake.settings["progress"] = 0
        run = cli("calibrate", "--port", fake.port, "--samples", "150")
        assert fake.settings["progress"] == 0
    assert run.code == 0, run.err
    assert "config progress 1" in fake.commands and "config progress 0" in fake.commands
    assert "/150 samples | coverage" in run.err


def test_progress_says_when_the_warm_up_starts_the_count_over():
    # at 50 Hz, a `p` line every 25 samples: the sums start over at 32 and 64
    view = calibrate.ProgressView(1000)
    texts = [view.text(parse_line(f"p n={n} cov=0.1000 res=- hint=-z gated=0"))
             for n in (25, 18, 11, 36, 61)]
    warm = [calibrate.WARM_UP_NOTE in t for t in texts]
    assert warm == [False, True, True, False, False]
    assert texts[1].startswith("[") and "18/1000 samples" in texts[1]


def test_progress_text_counts_the_gated_spikes():
    line = parse_line("p n=120 cov=0.5000 res=- hint=-z gated=3")
    assert calibrate.progress_text(line, 300).endswith("least covered: -z | 3 spikes kept out")
    quiet = parse_line("p n=120 cov=0.5000 res=- hint=-z gated=0")
    assert "spikes" not in calibrate.progress_text(quiet, 300)
    old = parse_line("p n=120 cov=0.5000 res=- hint=-z")  # firmware before the gate
    assert calibrate.progress_text(old, 0).endswith("least covered: -z")


def test_a_failed_fit_exits_1_with_the_reason(cli):
    same = np.tile([[100, 200, 300, 0, 0, 16384]], (50, 1))
    with FakeBoard(samples=same, speed=20.0) as fake:
        run = cli("calibrate", "--port", fake.port, "--samples", "100", "--save", "--json")
        stored = fake.stored
    assert run.code == 1
    d = run.json()
    assert d["status"] == "all_alike" and d["A_inv"] == [[0.0] * 3] * 3 and stored is None
    assert "every sample is the same" in run.err and "not saved: the fit failed" in run.err


def test_no_sensor_is_a_device_error(cli):
    with FakeBoard(sensor_ok=False) as fake:
        run = cli("calibrate", "--port", fake.port)
    assert run.code == 1 and "`cal start auto 1000`: sensor: the sensor is absent" in run.err


# ---- pieces ------------------------------------------------------------------------------


def test_verdict_limits():
    assert judge(0.005, 0.95, 48.0).word == "good"
    assert judge(0.03, 0.95, 48.0).word == "fair"
    assert judge(0.005, 0.5, 48.0).word == "fair"
    poor = judge(0.08, 0.2, 48.0)
    assert poor.word == "poor" and len(poor.reasons) == 2 and "more directions" in poor.reasons[1]
    assert judge(0.005, 0.95, 120.0).word == "fair"


def test_reading_a_stop_reply():
    lines = [
        "* result status=ok model=full n=900 field=6.00012000e+03 field_uT=48.001 "
        "res=5.1e-03 cov=0.9861 fs=2 branch=lg reason=bic",
        "* A_inv 1.7e-04 0 0 0 1.7e-04 0 0 0 1.7e-04",
        "* b -1.0e+02 2.0e+02 3.5e+01",
        "* residuals sphere=1.8e-01 axis=1.0e-01 full=5.1e-03",
    ]
    reply = Reply("cal stop", parse_line("ok model=full saved=no"), tuple(map(parse_line, lines)))  # type: ignore[arg-type]
    fit = calibrate.fit_from_stop(reply)
    assert fit.ok and fit.result.model_residuals == {"sphere": 0.18, "axis": 0.1, "full": 0.0051}
    assert fit.result.b.tolist() == [-100.0, 200.0, 35.0] and fit.field_ut == 48.001
    failed = Reply(
        "cal stop",
        parse_line("err invalid_cal field field strength implausible"),  # type: ignore[arg-type]
        (parse_line("* result status=ok model=sphere n=40 field=9e+04 fs=2"),),  # type: ignore[arg-type]
    )
    bad = calibrate.fit_from_stop(failed)
    assert not bad.ok and bad.result.status == "invalid_cal" and "field" in bad.result.message


class Person(Console):
    def __init__(self, answers: list[bool]) -> None:
        super().__init__(io.StringIO(), io.StringIO(), io.StringIO())
        self.answers = answers
        self.asked: list[str] = []

    @property
    def interactive(self) -> bool:
        return True

    def ask(self, question: str) -> bool:
        self.asked.append(question)
        return self.answers.pop(0)


def choice(person: Console, stored: bool, save=None, yes=False, ok=True, saved=False) -> str:
    result = FitResult(status="ok" if ok else "too_few", model="full", engine="board", n=10)
    fit = BoardFit(result, 2, 48.0, saved, None)
    return save_choice(argparse.Namespace(save=save, yes=yes), person, fit, stored)


def test_save_questions_on_a_terminal():
    asks = Person([True])
    assert choice(asks, stored=False) == "" and "Save this calibration" in asks.asked[0]
    no = Person([False])
    assert choice(no, stored=True).startswith("not saved") and "replacing" in no.asked[0]
    overwrite = Person([False])
    assert "kept" in choice(overwrite, stored=True, save=True) and "Replace" in overwrite.asked[0]
    silent = Person([])
    assert choice(silent, stored=True, save=True, yes=True) == ""
    assert choice(silent, stored=False, save=True) == ""  # nothing to overwrite: no question
    assert choice(silent, stored=True, save=False).startswith("not saved (--no-save)")
    assert choice(silent, stored=False, ok=False) == "not saved: the fit failed"
    assert choice(silent, stored=False, saved=True).startswith("saved by the board")
    assert silent.asked == []


class Terminal:
    """A pseudo-terminal as the user's stdin and stderr."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        self.seen = ""

    def wait_for(self, text: str, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.seen:
            assert time.monotonic() < deadline, f"{text!r} never shown; saw {self.seen[-500:]!r}"
            ready, _, _ = select.select([self.master], [], [], 0.1)
            if ready:
                self.seen += os.read(self.master, 4096).decode(errors="replace")

    def type(self, text: str) -> None:
        os.write(self.master, text.encode())


def test_on_a_terminal_enter_stops_and_it_asks_before_saving(tmp_path):
    term = Terminal()
    with fast() as fake:
        proc = subprocess.Popen(
            [str(IRONFIT), "calibrate", "--port", fake.port, "--samples", "0"],
            stdin=term.slave,
            stdout=subprocess.PIPE,
            stderr=term.slave,
            text=True,
            cwd=tmp_path,
        )
        os.close(term.slave)
        term.wait_for("samples (Enter or Ctrl-C to stop)")
        term.wait_for("\r")  # the status line is redrawn in place
        time.sleep(0.3)
        term.type("\n")
        term.wait_for("Save this calibration to EEPROM? [y/N] ")
        term.type("y\n")
        term.wait_for("saved to EEPROM, seq 1")
        out, _ = proc.communicate(timeout=20)
        stored = fake.stored
    os.close(term.master)
    assert proc.returncode == 0, term.seen
    assert "cal stop" in fake.commands and stored is not None
    assert out.startswith("ok: model full (frobenius, bic), solved on the board")
    assert "\x1b[K" in term.seen  # the line is cleared after each redraw


def test_an_uncertain_refusal_says_its_cause():
    """`invalid_cal uncertain` with the predicted error at the limit or above: collect more;
    below it the board refused samples that scatter more than sensor noise (with the
    noise-bias correction, docs/MODELS.md "When the board refuses"): say so."""
    far = calibrate.uncertain_refusal(3.4)
    assert "predicted error is 3.40 degrees" in far and "collect more" in far
    noisy = calibrate.uncertain_refusal(0.7)
    assert "scatter more than sensor noise" in noisy and "predicted" not in noisy
