"""`ironfit record` against the fake board: the recording format, limits, Ctrl-C."""

from __future__ import annotations

import numpy as np
from fakeboard import FakeBoard, interrupt, start_cli

from ironfit import csvio


def test_record_samples(cli, tmp_path):
    with FakeBoard(speed=20.0) as fake:
        run = cli("record", "--port", fake.port, "r.csv", "--samples", "120")
    assert run.code == 0, run.err
    text = (tmp_path / "r.csv").read_text()
    assert text.startswith("# ironfit record, ")
    assert "# magnetometer +-2 gauss (0.080 mgauss per count), 50 Hz" in text
    table = csvio.read_table(tmp_path / "r.csv")
    assert table.names == (*csvio.REQUIRED_COLUMNS, "t_ms")
    assert table.values.shape == (120, 7)
    t = table.values[:, 6]
    assert t[0] == 0 and np.all(np.diff(t) > 0)
    assert np.allclose(np.diff(t), 20, atol=1)  # every sample at 50 Hz
    mag = table.values[:, :3].astype(int)
    rows = fake.samples[:, :3]
    start = next(i for i in range(len(rows)) if (rows[i] == mag[0]).all())
    served = rows[(start + np.arange(120)) % len(rows)]  # the fake loops over its samples
    assert (served == mag).all()  # the sensor's samples, in order
    assert "stream raw 50" in fake.commands and fake.commands[-1] == "stop"
    assert "r.csv: 120 samples in" in run.err


def test_record_seconds_of_board_time(cli, tmp_path):
    with FakeBoard(speed=10.0) as fake:
        run = cli("record", "--port", fake.port, "r.csv", "--seconds", "2", "--rate", "25")
    assert run.code == 0, run.err
    t = csvio.read_table(tmp_path / "r.csv").values[:, 6]
    assert t[-1] < 2000 and len(t) in (49, 50, 51)
    assert "stream raw 25" in fake.commands


def test_record_until_ctrl_c_writes_the_file(tmp_path):
    with FakeBoard(speed=5.0) as fake:
        proc = start_cli("record", "--port", fake.port, "r.csv", cwd=tmp_path)
        code, _, err = interrupt(proc, lambda: fake.stream_lines >= 20)
    assert code == 0, err
    assert fake.commands[-1] == "stop"
    assert csvio.read_table(tmp_path / "r.csv").values.shape[1] == 7


def test_bad_limits(cli):
    assert cli("record", "r.csv", "--samples", "0").code == 2
    assert cli("record", "r.csv", "--seconds", "-1").code == 2
    assert cli("record", "r.csv", "--samples", "5", "--seconds", "1").code == 2


def test_an_unwritable_file(cli, tmp_path):
    with FakeBoard(speed=20.0) as fake:
        run = cli("record", "--port", fake.port, str(tmp_path / "no" / "r.csv"), "--samples", "5")
    assert run.code == 2 and "cannot write" in run.err and "Traceback" not in run.err
