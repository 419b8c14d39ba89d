"""The ironfit serial protocol, host side (docs/PROTOCOL.md): one class, `Board`.

    board = Board(serial.Serial("/dev/ttyACM0", 115200, timeout=0.02), "/dev/ttyACM0")
    board.handshake()                       # ping until `ok pong`, then `info`
    reply = board.check_command("cal get")  # DeviceError on `err CODE ...`
    reply.line("A_inv").floats(9)           # the 9 numbers of `* A_inv ...`

`Board` owns the port (anything with pyserial's `read`/`write`), frames lines,
matches each command with its one final line, collects the `*` data lines
and routes the `p`/`s`/`!` lines, which may arrive anywhere, to subscribers
or a queue. Lines that are not protocol lines (bootloader noise, another
sketch) are counted and skipped. Every problem is an IronfitError with a
message for a person; `Trace` logs every line with a timestamp.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, TextIO

import serial

from .errors import EXIT_BAD_INPUT, EXIT_FIT_FAILED, IronfitError
from .status import Status

BAUD_RATE = 115200
PROTOCOL_VERSION = 1
FIRMWARE_NAME = "ironfit"  # the boot line says fw=ironfit/VERSION
MAX_COMMAND_CHARS = 160  # the board discards longer lines (err line_too_long)

COMMAND_TIMEOUT_S = 2.0  # most commands answer within milliseconds
HANDSHAKE_TIMEOUT_S = 3.0  # an Uno resets on open; its bootloader waits about 1 s
PING_INTERVAL_S = 0.25  # pings lost in a reset are sent again this often
QUIET_S = 0.15  # after the first pong: silence that ends late answers to earlier pings
READ_SLICE_S = 0.02  # port read timeout: how often a wait checks its deadline
MAX_LINE_BYTES = 1024  # longer without a newline: noise, not a protocol line
ASYNC_QUEUE_LINES = 4096  # unread p/s/! lines kept (the oldest go first)

TAG_OK, TAG_ERR, TAG_DATA = "ok", "err", "*"
TAG_PROGRESS, TAG_STREAM, TAG_EVENT = "p", "s", "!"
FINAL_TAGS = (TAG_OK, TAG_ERR)
ASYNC_TAGS = (TAG_PROGRESS, TAG_STREAM, TAG_EVENT)
TAGS = (*FINAL_TAGS, TAG_DATA, *ASYNC_TAGS)  # docs/PROTOCOL.md, "Lines from the board"

# The error table of docs/PROTOCOL.md (a test parses the document and compares):
# what each code means for the person at the terminal, with what to do about it.
ERROR_TEXT: dict[str, str] = {
    "unknown_command": "the board does not know this command (firmware older than these tools?)",
    "bad_args": "the board refused the arguments (wrong number or form, or out of range)",
    "line_too_long": "the command line was longer than 160 characters",
    "bad_char": "the command line held a byte outside printable ASCII",
    "busy": "a calibration collection is running (`cal stop` ends it)",
    "not_collecting": "no collection of this kind is running",
    "nothing_to_save": "nothing to save: the calibration in use is the identity or already stored",
    "none_stored": "no calibration is stored in the board's EEPROM",
    "no_cal": "no calibration in use: calibrate, upload or load one first",
    "invalid_cal": "the board's validation rejected the calibration",
    "sensor": "the sensor is absent or failing (`ironfit info` shows its status; "
    "check the wiring, docs/WIRING.md)",
    "eeprom": "the EEPROM write could not be verified (worn or faulty EEPROM?)",
    **{s.wire_name: s.message for s in Status if s not in (Status.OK, Status.BAD_ARG)},
}


# ---- errors ---------------------------------------------------------------------


class BoardError(IronfitError):
    """The board cannot be used: port problems, no answer, not ironfit, broken replies."""

    status = "no_board"
    exit_code = EXIT_BAD_INPUT


class PortError(BoardError):
    """The serial port could not be opened or was lost (pyserial's SerialException)."""

    status = "port_error"


class NoAnswerError(BoardError):
    """The board did not answer in time."""

    status = "no_answer"


class NotIronfitError(BoardError):
    """Something answers, but it is not the ironfit firmware, or not protocol 1."""

    status = "wrong_firmware"


class ProtocolError(BoardError):
    """A reply that does not follow docs/PROTOCOL.md."""

    status = "protocol_error"


class BoardResetError(BoardError):
    """The board restarted (boot line) while a command waited for its answer."""

    status = "board_reset"


class DeviceError(IronfitError):
    """The board answered `err CODE message`."""

    exit_code = EXIT_FIT_FAILED

    def __init__(self, command: str, code: str, message: str = "") -> None:
        self.command = command
        self.code = code
        self.board_message = message
        self.status = code
        super().__init__(f"`{command}`: {code}: {describe_error(code, message)}")


def describe_error(code: str, board_message: str = "") -> str:
    """Text for an error code; invalid_cal carries its REASON, unknown codes the board's text."""
    text = ERROR_TEXT.get(code)
    if text is None:
        return board_message or "an error code these tools do not know"
    if code == "invalid_cal" and board_message:
        return f"{text}: {board_message}"
    return text


# ---- lines ----------------------------------------------------------------------


@dataclass(frozen=True)
class Line:
    """One protocol line: its tag, the words after it, and the key=value words among them."""

    text: str
    tag: str
    words: tuple[str, ...]

    @property
    def args(self) -> tuple[str, ...]:
        """The words that are not key=value."""
        return tuple(w for w in self.words if "=" not in w)

    @property
    def fields(self) -> dict[str, str]:
        return dict(w.split("=", 1) for w in self.words if "=" in w)

    @property
    def name(self) -> str:
        """The first word after the tag ("" if none): `* A_inv ...` -> "A_inv"."""
        return self.words[0] if self.words else ""

    def floats(self, count: int) -> list[float]:
        """The `count` numbers after the name word (`* b 1.0 2.0 3.0`)."""
        values = self.words[1:]
        if len(values) != count:
            raise ProtocolError(f"expected {count} numbers in {self.text!r}")
        return [parse_float(v, self.text) for v in values]


def parse_line(text: str) -> Line | None:
    """The protocol line in `text` (no newline), or None if it is not one (noise)."""
    text = text.replace("\r", "").replace("\t", " ")
    if not text or not all(" " <= c <= "~" for c in text):
        return None
    words = text.split()
    if not words or words[0] not in TAGS:
        return None
    return Line(text, words[0], tuple(words[1:]))


def parse_float(text: str, where: str) -> float:
    """A finite number of a reply line (ProtocolError for anything else, nan and inf too)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise ProtocolError(f"{text!r} is not a finite number in {where!r}")
    return value


def parse_int(text: str, where: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ProtocolError(f"{text!r} is not an integer in {where!r}") from None


def field_of(line: Line, key: str) -> str:
    """A required key=value field of a line."""
    value = line.fields.get(key)
    if value is None:
        raise ProtocolError(f"no {key}= field in {line.text!r}")
    return value


@dataclass(frozen=True)
class Reply:
    """The answer to one command: its final line and the `*` lines before it."""

    command: str
    final: Line
    data: tuple[Line, ...]

    @property
    def ok(self) -> bool:
        return self.final.tag == TAG_OK

    @property
    def code(self) -> str:
        """The error code of an `err` reply ("" for `ok`)."""
        return "" if self.ok else self.final.name

    @property
    def message(self) -> str:
        """The board's message after the error code."""
        return "" if self.ok else " ".join(self.final.words[1:])

    @property
    def fields(self) -> dict[str, str]:
        return self.final.fields

    def lines(self, name: str) -> list[Line]:
        """The data lines whose first word is `name`."""
        return [d for d in self.data if d.name == name]

    def line(self, name: str) -> Line:
        """The one data line named `name` (ProtocolError if absent)."""
        found = self.lines(name)
        if not found:
            raise ProtocolError(f"the reply to `{self.command}` has no `* {name}` line")
        return found[0]


# ---- tracing --------------------------------------------------------------------


class Trace:
    """Every line in and out with the seconds since the port was opened (for bug reports)."""

    def __init__(self, stream: TextIO, clock: Callable[[], float] = time.monotonic) -> None:
        self._stream = stream
        self._clock = clock
        self._start = clock()

    def __call__(self, direction: str, text: str) -> None:
        """direction: `>` sent, `<` received, `?` noise (shown as repr), `#` a note."""
        self._stream.write(f"[{self._clock() - self._start:9.3f}] {direction} {text}\n")
        self._stream.flush()


# ---- the board --------------------------------------------------------------------


class SerialLike(Protocol):
    """What Board needs of a port: pyserial's read and write."""

    def read(self, size: int = ...) -> bytes: ...

    def write(self, data: bytes) -> int | None: ...


Listener = Callable[[Line], None]


class _Sent:
    """One command on its way: its final line is still to come."""

    def __init__(self, text: str) -> None:
        self.text = text


class Board:
    """An ironfit board on a serial port.

    Each command gets exactly one final line (`ok ...` or `err ...`), in the
    order sent. A command that timed out still counts: its late answer is
    recognised and dropped when it comes, never taken for a later command's.
    """

    def __init__(self, port: SerialLike, name: str = "", trace: Trace | None = None) -> None:
        self.port = port
        self.name = name or str(getattr(port, "port", None) or "the board")
        self._trace = trace
        self._buf = bytearray()
        self._sent: deque[_Sent] = deque()  # waiting for their final lines, oldest first
        self._stale = 0  # final lines still to come for commands given up on
        self._data: list[Line] = []  # `*` lines of the reply in progress
        self._queue: deque[Line] = deque(maxlen=ASYNC_QUEUE_LINES)
        self._listeners: dict[str, Listener] = {}
        self.noise_lines = 0  # lines that were not protocol lines
        self.last_noise = ""
        self.protocol_lines = 0  # lines that were
        self.last_line = ""
        self.boot: Line | None = None  # the last `! boot` line seen
        self.info: Reply | None = None  # the handshake's `info` reply
        self._late_pongs = False  # drop `ok pong` lines (the handshake's info)
        if hasattr(port, "timeout"):
            port.timeout = READ_SLICE_S  # type: ignore[attr-defined]

    # --- commands -------------------------------------------------------------

    def command(self, text: str, timeout: float = COMMAND_TIMEOUT_S) -> Reply:
        """Sends `text` and returns its reply (ok or err); NoAnswerError after `timeout` s."""
        sent = self._send(text)
        deadline = time.monotonic() + timeout
        while True:
            reply = self._next_reply(deadline)
            if reply is None:
                self._give_up()
                raise NoAnswerError(
                    f"no answer to `{text}` from {self.name} within {timeout:.1f} s "
                    "(is the board still connected and running the ironfit firmware?)"
                )
            if reply[0] is sent:
                return reply[1]

    def check_command(self, text: str, timeout: float = COMMAND_TIMEOUT_S) -> Reply:
        """command(), raising DeviceError(code, message) for an `err` reply."""
        reply = self.command(text, timeout)
        if not reply.ok:
            raise DeviceError(text, reply.code, reply.message)
        return reply

    def pipeline(
        self, texts: Iterable[str], window: int, timeout: float = COMMAND_TIMEOUT_S
    ) -> Iterator[Reply]:
        """The replies of many commands, in order, with up to `window` of them in flight.

        Keep window x line length within the board's receive buffer (64 bytes
        on an Uno). `timeout` applies to each reply.
        """
        pending = iter(texts)
        more = True
        while True:
            while more and len(self._sent) < window:
                text = next(pending, None)
                if text is None:
                    more = False
                else:
                    self._send(text)
            if not self._sent:
                return
            waiting = self._sent[0].text
            reply = self._next_reply(time.monotonic() + timeout)
            if reply is None:
                self._give_up()
                raise NoAnswerError(
                    f"no answer to `{waiting}` from {self.name} within {timeout:.1f} s"
                )
            yield reply[1]

    # --- lines that are not replies ----------------------------------------------

    def subscribe(self, tag: str, listener: Listener | None) -> None:
        """Send `tag` lines (p, s or !) to listener instead of the queue (None: the queue again)."""
        if tag not in ASYNC_TAGS:
            raise ValueError(f"only {ASYNC_TAGS} lines can be subscribed to, not {tag!r}")
        if listener is None:
            self._listeners.pop(tag, None)
        else:
            self._listeners[tag] = listener

    def next_async(self, timeout: float) -> Line | None:
        """The next queued or arriving p/s/! line, or None after `timeout` s."""
        deadline = time.monotonic() + timeout
        while not self._queue:
            line = self._next_line(deadline)
            if line is None:
                return None
            self._file(line)
        return self._queue.popleft()

    def drain(self, quiet_s: float) -> None:
        """Reads (and files) lines until nothing arrived for `quiet_s` s."""
        while (line := self._next_line(time.monotonic() + quiet_s)) is not None:
            self._file(line)

    # --- the handshake ------------------------------------------------------------

    def handshake(self, timeout: float = HANDSHAKE_TIMEOUT_S) -> Reply:
        """`ping` until `ok pong` (the board may be resetting), then `info`, checked.

        Returns the info reply (also kept as self.info). NoAnswerError if
        nothing answers, NotIronfitError for another firmware or protocol.
        """
        self._reset_input()
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise NoAnswerError(self._no_answer_message(timeout))
            self._forget()  # pings lost in a reset are never answered
            try:
                reply = self.command("ping", min(PING_INTERVAL_S, left))
            except (NoAnswerError, BoardResetError):
                continue
            if reply.ok and reply.final.args == ("pong",):
                break
        self.drain(QUIET_S)
        self._forget()
        self._late_pongs = True  # answers to earlier pings may still come: never info's
        try:
            self.info = self._checked_info()
        finally:
            self._late_pongs = False
        return self.info

    def _checked_info(self) -> Reply:
        self._check_boot_line()
        reply = self.command("info")
        fw = reply.lines("fw")
        proto = reply.lines("proto")
        if not reply.ok or not fw or not proto:
            raise NotIronfitError(
                f"{self.name} answers `ping` but not `info` as the ironfit firmware does "
                f"(got {reply.final.text!r}): another firmware? Flash ironfit (`make flash`)"
            )
        version = proto[0].words[1:2]
        if version != (str(PROTOCOL_VERSION),):
            theirs = " ".join(version) or "?"
            raise NotIronfitError(
                f"{self.name} runs ironfit firmware {' '.join(fw[0].words[1:])} speaking protocol "
                f"{theirs}; these host tools speak protocol {PROTOCOL_VERSION}: use host tools and "
                "firmware of the same release (flash the firmware of this checkout: `make flash`)"
            )
        return reply

    def _check_boot_line(self) -> None:
        if self.boot is None:
            return
        fw = self.boot.fields.get("fw", "")
        if fw.split("/", 1)[0] != FIRMWARE_NAME:
            raise NotIronfitError(
                f"{self.name} booted firmware {fw or '(unnamed)'}, not {FIRMWARE_NAME}: "
                "flash ironfit (`make flash`)"
            )

    def _no_answer_message(self, timeout: float) -> str:
        text = f"no answer from {self.name} after {timeout:.1f} s: is the ironfit firmware flashed?"
        if self.protocol_lines:
            text += (
                f" The board sends ironfit lines ({self.protocol_lines}, last {self.last_line!r}) "
                "but answers no command: firmware without the serial shell (an older build)? "
                "Flash this checkout's firmware (`make flash`)."
            )
        elif self.noise_lines:
            text += (
                f" The port talks ({self.noise_lines} lines, last {self.last_noise!r}) but not the "
                "ironfit protocol: another sketch, or a wrong baud rate (ironfit uses 115200)?"
            )
        else:
            text += " Nothing came back: check the port (--port), the cable, and `make flash`."
        return text

    # --- internals ------------------------------------------------------------------

    def _note(self, direction: str, text: str) -> None:
        if self._trace is not None:
            self._trace(direction, text)

    def _send(self, text: str) -> _Sent:
        if "\n" in text or not all(" " <= c <= "~" for c in text):
            raise ValueError(f"a command line is printable ASCII on one line: {text!r}")
        if len(text) > MAX_COMMAND_CHARS:
            raise ValueError(f"command longer than {MAX_COMMAND_CHARS} characters: {text!r}")
        self._note(">", text)
        try:
            self.port.write(text.encode("ascii") + b"\n")
        except (serial.SerialException, OSError) as exc:
            raise PortError(f"{self.name}: writing failed: {exc} (board unplugged?)") from None
        sent = _Sent(text)
        self._sent.append(sent)
        return sent

    def _give_up(self) -> None:
        """The commands in flight will not be waited for: their answers, if any, are stale."""
        self._stale += len(self._sent)
        self._sent.clear()

    def _forget(self) -> None:
        """Expect nothing more (after a reset, or the handshake's late pongs)."""
        self._stale = 0
        self._sent.clear()
        self._data.clear()

    def _reset_input(self) -> None:
        reset = getattr(self.port, "reset_input_buffer", None)
        if reset is not None:
            try:
                reset()
            except (serial.SerialException, OSError) as exc:
                raise PortError(f"{self.name}: {exc}") from None
        self._buf.clear()
        self._forget()

    def _next_reply(self, deadline: float) -> tuple[_Sent, Reply] | None:
        """The next reply to a command in flight, with that command; None at the deadline."""
        while True:
            line = self._next_line(deadline, waiting=bool(self._sent))
            if line is None:
                return None
            reply = self._file(line)
            if reply is not None:
                return reply

    def _file(self, line: Line) -> tuple[_Sent, Reply] | None:
        """Puts a line where it belongs; a final line gives the reply of its command."""
        if line.tag == TAG_DATA:
            self._data.append(line)
            return None
        if line.tag in ASYNC_TAGS:
            listener = self._listeners.get(line.tag)
            if listener is not None:
                listener(line)
            else:
                self._queue.append(line)
            return None
        data, self._data = tuple(self._data), []
        if self._late_pongs and line.args == ("pong",):
            self._note("#", "late answer to a handshake ping: dropped")
            return None
        if self._stale:
            self._stale -= 1
            self._note("#", "late answer to a command given up on: dropped")
            return None
        if not self._sent:
            self._note("#", "an answer to no command: dropped")
            return None
        sent = self._sent.popleft()
        return sent, Reply(sent.text, line, data)

    def _next_line(self, deadline: float, waiting: bool = False) -> Line | None:
        """The next protocol line before `deadline` (noise skipped), or None."""
        while True:
            raw = self._read_raw_line(deadline)
            if raw is None:
                return None
            line = parse_line(raw.decode("latin-1"))
            if line is None:
                if raw.strip():
                    self.noise_lines += 1
                    self.last_noise = raw.decode("latin-1")[:60]
                    self._note("?", repr(raw))
                continue
            self._note("<", line.text)
            self.protocol_lines += 1
            self.last_line = line.text[:60]
            if line.tag == TAG_EVENT and line.name == "boot":
                self._booted(line, waiting)
            return line

    def _booted(self, line: Line, waiting: bool) -> None:
        self.boot = line
        in_flight = [s.text for s in self._sent]
        self._forget()  # a restarted board answers nothing sent before
        if waiting and in_flight:
            raise BoardResetError(
                f"{self.name} restarted while `{in_flight[0]}` waited for its answer "
                "(power supply, a brown-out, or another program opening the port?)"
            )

    def _read_raw_line(self, deadline: float) -> bytes | None:
        while True:
            end = self._buf.find(b"\n")
            if end >= 0:
                raw = bytes(self._buf[:end])
                del self._buf[: end + 1]
                return raw
            if len(self._buf) > MAX_LINE_BYTES:
                raw = bytes(self._buf)
                self._buf.clear()
                return raw
            if time.monotonic() >= deadline:
                return None
            self._buf += self._read_chunk()

    def _read_chunk(self) -> bytes:
        try:
            waiting = getattr(self.port, "in_waiting", 0)
            return bytes(self.port.read(max(1, waiting)))
        except (serial.SerialException, OSError) as exc:
            raise PortError(f"{self.name}: reading failed: {exc} (board unplugged?)") from None


# ---- typed views of reply fields ------------------------------------------------------


@dataclass(frozen=True)
class CalFields:
    """The calibration fields of docs/PROTOCOL.md (`* cal active ...`, `! cal done ...`)."""

    model: str  # "identity" when uncalibrated
    status: str = "ok"
    n: int = 0  # samples
    field: float = 0.0  # counts
    field_ut: float = 0.0  # microtesla
    residual_rms: float = 0.0  # fraction of the field
    coverage: float = 0.0  # 0..1
    error_deg: float | None = None  # predicted worst-direction error, degrees (fits only)
    fs: int = 0  # gauss
    source: str = ""  # board, host, motioncal
    saved: bool = False
    seq: int | None = None

    @property
    def identity(self) -> bool:
        return self.model == "identity"

    def to_json(self) -> dict[str, Any]:
        out = {
            "model": self.model,
            "n": self.n,
            "field": self.field,
            "field_uT": self.field_ut,
            "residual_rms": self.residual_rms,
            "coverage": self.coverage,
            "fs": self.fs,
            "source": self.source,
            "saved": self.saved,
            "seq": self.seq,
        }
        if self.error_deg is not None:  # a fit's line; a stored record has none
            out["error_deg"] = self.error_deg
        return out


def cal_fields(line: Line) -> CalFields:
    """The calibration fields of a line (`model=` required; numbers default to 0)."""
    f = line.fields
    text = line.text

    def num(key: str) -> float:
        return parse_float(f[key], text) if key in f and f[key] != "-" else 0.0

    def integer(key: str) -> int:
        return parse_int(f[key], text) if key in f else 0

    return CalFields(
        model=field_of(line, "model"),
        status=f.get("status", "ok"),
        n=integer("n"),
        field=num("field"),
        field_ut=num("field_uT"),
        residual_rms=num("res"),
        coverage=num("cov"),
        error_deg=num("perr") if "perr" in f else None,
        fs=integer("fs"),
        source=f.get("source", ""),
        saved=f.get("saved") == "yes",
        seq=parse_int(f["seq"], text) if "seq" in f else None,
    )


def fields_as_numbers(fields: Mapping[str, str]) -> dict[str, Any]:
    """key=value fields with integers and finite floats converted; other values stay text."""
    out: dict[str, Any] = {}
    for key, value in fields.items():
        try:
            out[key] = int(value)
        except ValueError:
            try:
                number = float(value)
            except ValueError:
                number = math.nan
            out[key] = number if math.isfinite(number) else value
    return out
