"""The protocol client (ironfit.device.Board) against the fake board and scripted ports."""

from __future__ import annotations

import io
import re
import time
from pathlib import Path

import pytest
import serial
from fakeboard import FakeBoard

from ironfit import device
from ironfit.device import (
    Board,
    BoardResetError,
    DeviceError,
    NoAnswerError,
    NotIronfitError,
    ProtocolError,
    Trace,
    parse_line,
)
from ironfit.ports import open_serial

DOC = Path(__file__).resolve().parents[2] / "docs" / "PROTOCOL.md"


def doc_table(heading: str) -> list[list[str]]:
    """The rows (cells) of the first table after a heading of docs/PROTOCOL.md."""
    text = DOC.read_text(encoding="utf-8")
    start = text.index(f"## {heading}\n")
    rows = []
    for line in text[start:].splitlines()[1:]:
        if line.startswith("## "):
            break
        if line.startswith("|") and not line.startswith("| ---"):
            rows.append([c.strip() for c in line.strip("|").split(" | ")])
    return rows[1:]  # without the header row


def board_on(fake: FakeBoard, trace: io.StringIO | None = None) -> Board:
    return Board(open_serial(fake.port), fake.port, Trace(trace) if trace is not None else None)


# ---- the document --------------------------------------------------------------------


def test_error_table_matches_the_protocol_document():
    documented = set()
    for row in doc_table("Error codes"):
        documented |= set(re.findall(r"`([a-z_]+)`", row[0]))
    assert documented == set(device.ERROR_TEXT)
    assert all(text and text[0].islower() for text in device.ERROR_TEXT.values())


def test_tags_match_the_protocol_document():
    text = DOC.read_text(encoding="utf-8")
    table = text[text.index("## Lines from the board") : text.index("## Boot")]
    tags = re.findall(r"^\| `(.)` \|", table, flags=re.M) + re.findall(
        r"^\| `(ok|err)` \|", table, flags=re.M
    )
    assert set(tags) == set(device.TAGS)


def test_line_limit_matches_the_protocol_document():
    assert f"at most **{device.MAX_COMMAND_CHARS} characters**" in DOC.read_text()
    assert f"**{device.BAUD_RATE} baud**" in DOC.read_text()


# ---- lines ------------------------------------------------------------------------------


def test_parse_line_tags_words_and_fields():
    line = parse_line("* sensor ok addr=0x1d id=0x49\r")
    assert line is not None and line.tag == "*" and line.name == "sensor"
    assert line.args == ("sensor", "ok") and line.fields == {"addr": "0x1d", "id": "0x49"}
    tabbed = parse_line("ok\tn=3")
    assert tabbed is not None and tabbed.fields == {"n": "3"}
    assert parse_line("* b 1e+00 -2.5 3").floats(3) == [1.0, -2.5, 3.0]  # type: ignore[union-attr]


@pytest.mark.parametrize("text", ["", "   ", "hello", "okay", "\x00ok", "ok caf\xe9", "s\x7f"])
def test_parse_line_noise_is_not_a_line(text):
    assert parse_line(text) is None


def test_floats_refuses_wrong_counts_and_non_numbers():
    line = parse_line("* b 1 2")
    assert line is not None
    with pytest.raises(ProtocolError, match="expected 3 numbers"):
        line.floats(3)
    for bad in ("* b 1 x 3", "* b 1 nan 3", "* b inf 2 3"):
        with pytest.raises(ProtocolError, match="not a finite number"):
            parse_line(bad).floats(3)  # type: ignore[union-attr]


def test_device_error_text_comes_from_the_table():
    err = DeviceError("cal load", "none_stored", "no calibration stored in EEPROM")
    assert str(err) == f"`cal load`: none_stored: {device.ERROR_TEXT['none_stored']}"
    assert err.code == err.status == "none_stored" and err.exit_code == 1
    reason = DeviceError("cal set ...", "invalid_cal", "field field strength implausible")
    assert "field field strength implausible" in str(reason)  # its REASON is shown
    odd = DeviceError("x", "new_code", "from a newer firmware")
    assert "from a newer firmware" in str(odd)


# ---- commands against the fake --------------------------------------------------------


def test_handshake_and_commands_with_interleaved_lines_and_noise():
    with FakeBoard(chatter=True, garbage=True) as fake:
        board = board_on(fake)
        info = board.handshake()
        assert info.line("fw").words[1] == "0.1.0" and len(info.data) == 9
        reply = board.check_command("cal get")
        assert [d.name for d in reply.data] == ["cal", "A_inv", "b"]
        assert reply.line("A_inv").floats(9)[0] == 1.0
        assert board.noise_lines >= 4  # two noise lines before each reply
        queued = [board.next_async(0.5) for _ in range(3)]
        assert {q.tag for q in queued if q is not None} <= {"p", "s", "!"}


def test_handshake_survives_a_reset_on_open_and_bootloader_garbage():
    with FakeBoard(boot_delay_s=0.6) as fake:
        board = board_on(fake)
        start = time.monotonic()
        board.handshake()
        assert 0.5 < time.monotonic() - start < 3.0
        assert board.boot is not None and board.boot.fields["fw"].startswith("ironfit/")
        assert board.check_command("ping").final.args == ("pong",)


def test_check_command_raises_device_error():
    with FakeBoard() as fake:
        board = board_on(fake)
        board.handshake()
        with pytest.raises(DeviceError) as caught:
            board.check_command("cal load")
        assert caught.value.code == "none_stored"
        reply = board.command("frobnicate")
        assert not reply.ok and reply.code == "unknown_command"
        assert reply.message == "see help"


def test_a_late_answer_is_never_taken_for_the_next_commands():
    with FakeBoard(reply_delay_s=0.4) as fake:
        board = board_on(fake)
        board.handshake(timeout=3.0)
        with pytest.raises(NoAnswerError, match=r"no answer to `cal get`.*within 0.1 s"):
            board.command("cal get", timeout=0.1)
        reply = board.command("config", timeout=3.0)
        assert reply.ok and reply.data[0].words == ("mag_fs", "2")  # not cal get's lines


def test_a_reset_while_waiting_is_reported():
    with FakeBoard(reset_on="cal status") as fake:
        board = board_on(fake)
        board.handshake()
        with pytest.raises(BoardResetError, match="restarted while `cal status`"):
            board.command("cal status")
        assert board.command("ping").ok  # usable again


def test_pipeline_keeps_order_and_window():
    with FakeBoard() as fake:
        board = board_on(fake)
        board.handshake()
        board.check_command("cal start full 0 host")
        lines = [f"feed {i} {2 * i} {-i}" for i in range(1, 41)]
        replies = list(board.pipeline(lines, window=3))
        assert [r.fields["n"] for r in replies] == [str(i) for i in range(1, 41)]
        assert [r.command for r in replies] == lines


def test_wrong_firmware_shell_is_a_clear_error():
    with FakeBoard(firmware="other-shell") as fake:
        with pytest.raises(NotIronfitError, match="answers `ping` but not `info`"):
            board_on(fake).handshake()


def test_another_sketch_talking_is_no_answer_with_what_it_said():
    with FakeBoard(firmware="chatty") as fake:
        with pytest.raises(NoAnswerError) as caught:
            board_on(fake).handshake(timeout=1.0)
    assert "after 1.0 s: is the ironfit firmware flashed?" in str(caught.value)
    assert "Hello from another sketch" in str(caught.value)


def test_silence_is_no_answer():
    with FakeBoard(firmware="silent") as fake:
        with pytest.raises(NoAnswerError, match="Nothing came back"):
            board_on(fake).handshake(timeout=0.6)


def test_protocol_mismatch_is_a_clear_error():
    with FakeBoard(proto=2) as fake:
        with pytest.raises(NotIronfitError, match="speaking protocol 2; these host tools speak"):
            board_on(fake).handshake()


def test_trace_logs_every_line_with_a_timestamp():
    out = io.StringIO()
    with FakeBoard(garbage=True) as fake:
        board_on(fake, out).handshake()
    lines = out.getvalue().splitlines()
    assert any(re.fullmatch(r"\[ *\d+\.\d{3}\] > ping", x) for x in lines)
    assert any(re.fullmatch(r"\[ *\d+\.\d{3}\] < ok pong", x) for x in lines)
    assert any(" ? b'status: 42" in x for x in lines)


def test_send_refuses_lines_the_board_would_discard():
    board = Board(serial.serial_for_url("loop://", timeout=0.01), "loop")
    with pytest.raises(ValueError, match="longer than 160"):
        board.command("x" * 161)
    with pytest.raises(ValueError, match="printable ASCII"):
        board.command("ping\nping")


class ScriptedPort:
    """The least a port needs: read(n) and write(data); no timeout, no in_waiting."""

    def __init__(self, script: dict[bytes, bytes]) -> None:
        self.script = script
        self.out = bytearray()

    def write(self, data: bytes) -> int:
        self.out += self.script.get(data, b"")
        return len(data)

    def read(self, size: int = 1) -> bytes:
        chunk, self.out = bytes(self.out[:size]), self.out[size:]
        return chunk


def test_any_object_with_read_and_write_is_a_port():
    port = ScriptedPort(
        {b"ping\n": b"! sensor ok\nok pong\n", b"x\n": b"* a\n* b\nerr bad_args no\n"}
    )
    board = Board(port, "scripted")
    assert board.command("ping").ok and board.next_async(0.01).name == "sensor"  # type: ignore[union-attr]
    reply = board.command("x")
    assert reply.code == "bad_args" and [d.name for d in reply.data] == ["a", "b"]
    with pytest.raises(NoAnswerError):
        board.command("unscripted", timeout=0.05)


def test_subscribers_get_their_lines():
    port = ScriptedPort({b"ping\n": b"p n=1\ns raw 1 2 3 4 5 6 7 -\nok pong\n"})
    board = Board(port, "scripted")
    seen = []
    board.subscribe("p", seen.append)
    board.command("ping")
    assert [x.tag for x in seen] == ["p"] and board.next_async(0.01).tag == "s"  # type: ignore[union-attr]
    with pytest.raises(ValueError):
        board.subscribe("*", seen.append)


def test_an_endless_line_is_noise_not_a_hang():
    port = ScriptedPort({b"ping\n": b"A" * 5000 + b"\nok pong\n"})
    board = Board(port, "scripted")
    assert board.command("ping").ok and board.noise_lines >= 1
