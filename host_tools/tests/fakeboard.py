"""A scripted ironfit board on a pseudo-terminal, following docs/PROTOCOL.md.

    with FakeBoard(chatter=True) as fake:
        run ironfit ... --port fake.port      # or serial.Serial(fake.port)

A thread plays the board: it answers every command of the protocol (the fit
is the NumPy reference, the sums are ironfit.moments), serves sensor
samples from a synthetic recording at the magnetometer's data rate on its
own clock, and sends `p`, `s` and `!` lines. Options make it misbehave the
ways a real line does: interleaved lines anywhere (`chatter`), noise lines
(`garbage`), slow answers, a bootloader delay with a reset on start, a reset
in the middle of a command, another firmware, another protocol version, a
corrupted moment sum.
"""

from __future__ import annotations

import errno
import os
import select
import signal
import subprocess
import sys
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import TracebackType

import numpy as np

from ironfit import moments, reference, synth
from ironfit.commands.verify import reference_fit
from ironfit.result import MODELS, FitResult
from ironfit.status import Status

VERSION = "0.1.0"
SENS_MGAUSS = {2: 0.080, 4: 0.160, 8: 0.320, 12: 0.479}
ODR_TEXT = {3: "3.125", 6: "6.25", 12: "12.5", 25: "25", 50: "50", 100: "100"}
SETTINGS = {
    "mag_fs": (2, 4, 8, 12),
    "mag_odr": (3, 6, 12, 25, 50, 100),
    "accel_fs": (2, 4, 6, 8, 16),
    "autosave": (0, 1),
    "progress": (0, 1),
}
MESSAGES = {  # the board's short texts (lib/ironfit/src/ifit_shell.c)
    "unknown_command": "see help",
    "bad_args": "wrong arguments",
    "line_too_long": "over 160 characters",
    "bad_char": "not printable ASCII",
    "busy": "cal stop first",
    "not_collecting": "no such collection",
    "nothing_to_save": "identity or stored",
    "none_stored": "EEPROM empty",
    "no_cal": "identity in use",
    "sensor": "absent or failing",
}
PROGRESS_MS = 500


def sci(v: float) -> str:
    return f"{v:.8e}"  # 9 significant digits, like the board


@dataclass
class Cal:
    model: str
    a_inv: list[float]  # 9, row-major, 1 / count
    b: list[float]  # counts
    field: float  # counts
    fs: int  # gauss
    source: str
    n: int = 0
    res: float = 0.0
    cov: float = 0.0
    seq: int = 0

    def fields(self, saved: bool) -> str:
        ut = self.field * SENS_MGAUSS[self.fs] * 0.1
        text = (
            f"model={self.model} status=ok n={self.n} field={sci(self.field)} field_uT={ut:.3f} "
            f"res={sci(self.res)} cov={self.cov:.4f} fs={self.fs} source={self.source}"
        )
        return text + (f" saved=yes seq={self.seq}" if saved else " saved=no")


@dataclass
class Collection:
    model: str
    target: int
    source: str  # "sensor" or "host"
    fs: int
    samples: list[tuple[int, int, int]] = field(default_factory=list)


class _Refused(Exception):
    def __init__(self, code: str, message: str = "") -> None:
        super().__init__(code)
        self.code = code
        self.message = message or MESSAGES.get(code, code)


def default_samples(n: int = 1500, seed: int = 5) -> np.ndarray:
    """n x 6 int (mag, accel) counts of a synthetic recording turned through every direction."""
    s = synth.generate(synth.SynthOptions(n=n, seed=seed))
    return np.hstack([s.mag, s.accel]).astype(int)


class FakeBoard:
    def __init__(
        self,
        *,
        firmware: str = "ironfit",  # "ironfit", "other-shell", "chatty", "silent"
        proto: int = 1,
        board: str = "uno",
        als: bool | None = False,  # `* fit als=on|off` (None: no such line, an older firmware)
        samples: np.ndarray | None = None,
        speed: float = 1.0,  # board milliseconds per wall millisecond
        chatter: bool = False,  # p/s/! lines between every line of every reply
        garbage: bool = False,  # noise lines before every reply
        reply_delay_s: float = 0.0,
        late_reply_s: dict[str, float] | None = None,  # prefix: reply this late, after the effect
        boot_delay_s: float = 0.0,  # input ignored this long after start (a bootloader)
        reset_on: str | None = None,  # a command starting so resets the board, unanswered
        corrupt_sum: int | None = None,  # `cal sums` adds 1 to this sum
        host_replaces: bool = False,  # an old firmware: a host collection replaces the calibration
        sensor_ok: bool = True,
        stored: Cal | None = None,
        active: Cal | None = None,  # default: the stored one
    ) -> None:
        self.firmware = firmware
        self.proto = proto
        self.board = board
        self.als = als
        self.samples = default_samples() if samples is None else np.asarray(samples, dtype=int)
        self.speed = speed
        self.chatter = chatter
        self.garbage = garbage
        self.reply_delay_s = reply_delay_s
        self.late_reply_s = late_reply_s or {}
        self.boot_delay_s = boot_delay_s
        self.reset_on = reset_on
        self.corrupt_sum = corrupt_sum
        self.host_replaces = host_replaces
        self.sensor_ok = sensor_ok
        self.stored = stored
        self.active = active if active is not None else (replace(stored) if stored else None)
        self.active_saved = self.active is not None and active is None
        self.settings = {"mag_fs": 2, "mag_odr": 50, "accel_fs": 2, "autosave": 0, "progress": 1}
        self.commands: list[str] = []  # every command line received
        self.collection: Collection | None = None
        self.last_sums: moments.MomentSums = moments.moment_sums(np.zeros((0, 3), dtype=int))
        self.state = "idle"
        self.stream: tuple[str, int] | None = None
        self.resets = 0
        self.stream_lines = 0  # `s` lines sent by the stream
        self.lock = threading.Lock()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._line = bytearray()
        self._spoiled = ""
        self._start = 0.0
        self._next_sample_ms = 0.0
        self._next_progress_ms = 0.0
        self._next_stream_ms = 0.0
        self._row = 0
        self._finish_after_reply = False

    # --- life cycle ------------------------------------------------------------

    def __enter__(self) -> FakeBoard:
        self._start = time.monotonic()
        self._thread.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._stop.set()
        self._thread.join(5)
        os.close(self._master)
        os.close(self._slave)

    def now_ms(self) -> float:
        return (time.monotonic() - self._start) * 1000.0 * self.speed

    # --- the board's loop -------------------------------------------------------

    def _run(self) -> None:
        booted = self.boot_delay_s == 0
        if booted:
            self._boot_line()
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.002)
            data = self._read() if ready else b""
            if not booted:
                if time.monotonic() - self._start < self.boot_delay_s:
                    continue  # the bootloader swallows what comes
                booted = True
                self._write(b"\x00\xfe\x7f\x10garbage\n", droppable=False)
                self._boot_line()
                data = b""
            for byte in data:
                self._byte(byte)
            with self.lock:
                self._tick()

    def _read(self) -> bytes:
        try:
            return os.read(self._master, 4096)
        except OSError:
            return b""

    def _write(self, data: bytes, droppable: bool) -> None:
        deadline = time.monotonic() + 2.0
        while data:
            try:
                data = data[os.write(self._master, data) :]
            except OSError as exc:
                if exc.errno != errno.EAGAIN or droppable or time.monotonic() > deadline:
                    return  # nobody reads: the line is lost, as on a real line
                time.sleep(0.001)

    def send(self, line: str, droppable: bool = False) -> None:
        self._write(line.encode() + b"\n", droppable)

    def _boot_line(self) -> None:
        if self.firmware == "chatty":
            self.send("Hello from another sketch")
            return
        if self.firmware != "ironfit":
            return
        cal = "stored" if self.active is not None else "none"
        sensor = "ok" if self.sensor_ok else "no_device"
        self.send(
            f"! boot fw=ironfit/{VERSION} proto={self.proto} board={self.board} "
            f"sensor={sensor} cal={cal}"
        )

    def _byte(self, byte: int) -> None:
        if byte == 0x0A:
            line, spoiled = self._line.decode("ascii", "replace"), self._spoiled
            self._line.clear()
            self._spoiled = ""
            with self.lock:
                self._line_in(line, spoiled)
        elif byte == 0x0D:
            pass
        elif not 0x20 <= byte <= 0x7E and byte != 0x09:
            self._spoiled = self._spoiled or "bad_char"
        elif len(self._line) >= 160:
            self._spoiled = "line_too_long"
        else:
            self._line.append(0x20 if byte == 0x09 else byte)

    def _line_in(self, line: str, spoiled: str) -> None:
        if self.firmware == "chatty":
            self.send("Hello from another sketch")
            return
        if self.firmware == "silent":
            return
        if self.garbage:
            self.send("\x01\x02 ~~~ noise ~~~")
            self.send("status: 42 (not a protocol line)")
        if self.reply_delay_s:
            time.sleep(self.reply_delay_s)
        if spoiled:
            self._reply([], f"err {spoiled} {MESSAGES[spoiled]}")
            return
        words = line.split()
        if not words:
            return
        self.commands.append(" ".join(words))
        if self.reset_on is not None and " ".join(words).startswith(self.reset_on):
            self.reset_on = None
            self._reset()
            return
        if self.firmware == "other-shell":
            self._reply([], "ok pong" if words == ["ping"] else "err unknown_command what?")
            return
        try:
            data, final = self._command(words)
        except _Refused as exc:
            data, final = [], f"err {exc.code} {exc.message}"
        for prefix, delay_s in self.late_reply_s.items():
            if line.startswith(prefix):
                time.sleep(delay_s)
        self._reply(data, final)
        if self._finish_after_reply:  # the event follows the reply, as on the board
            self._finish_after_reply = False
            self._finish_event()

    def _reply(self, data: list[str], final: str) -> None:
        for line in [*data, final]:
            if self.chatter:
                n = len(self._samples())
                self.send(f"p n={n} cov=0.1000 res=- hint=+z gated=0", droppable=True)
                self.send(f"s raw {int(self.now_ms())} 1 2 3 4 5 6 -", droppable=True)
                self.send("! sensor ok")
            self.send(line)

    def _reset(self) -> None:
        """Like the reset button: RAM state lost, EEPROM kept, boot line."""
        self.resets += 1
        self.collection = None
        self.state = "idle"
        self.stream = None
        self.active = replace(self.stored) if self.stored else None
        self.active_saved = self.active is not None
        self.settings = {"mag_fs": 2, "mag_odr": 50, "accel_fs": 2, "autosave": 0, "progress": 1}
        self._boot_line()

    # --- time: samples, stream, progress ---------------------------------------------

    def _tick(self) -> None:
        now = self.now_ms()
        period = 1000.0 / self.settings["mag_odr"]
        while self._next_sample_ms <= now:
            self._next_sample_ms += period
            if self.sensor_ok:
                self._sample(self._next_sample_ms)
        c = self.collection
        if c is not None and self.settings["progress"] and now >= self._next_progress_ms:
            self._next_progress_ms = now + PROGRESS_MS
            self.send(f"p n={len(c.samples)} cov=0.5000 res=- hint=-z gated=0", droppable=True)

    def _sample(self, t_ms: float) -> None:
        row = self.samples[self._row % len(self.samples)]
        self._row += 1
        mag = tuple(int(v) for v in row[:3])
        c = self.collection
        if c is not None and c.source == "sensor":
            c.samples.append(mag)  # type: ignore[arg-type]
            if c.target and len(c.samples) >= c.target:
                self._finish_event()
        if self.stream is not None and t_ms >= self._next_stream_ms:
            kind, rate = self.stream
            self._next_stream_ms = t_ms + 1000.0 / rate
            self.send(self._stream_line(kind, int(t_ms), row), droppable=True)
            self.stream_lines += 1

    def _stream_line(self, kind: str, t: int, row: np.ndarray) -> str:
        if kind == "raw":
            return f"s raw {t} " + " ".join(str(int(v)) for v in row[:6]) + " -"
        cal = self.active
        assert cal is not None
        h = np.array(cal.a_inv).reshape(3, 3) @ (row[:3] - np.array(cal.b))
        if kind == "unit":
            return f"s unit {t} {h[0]:.5f} {h[1]:.5f} {h[2]:.5f}"
        if kind == "cal":
            b = h * cal.field * SENS_MGAUSS[cal.fs] * 0.1
            return f"s cal {t} {b[0]:.3f} {b[1]:.3f} {b[2]:.3f} {np.linalg.norm(b):.3f}"
        return f"s heading {t} 123.45 1.00 -2.00"

    def _samples(self) -> list[tuple[int, int, int]]:
        return self.collection.samples if self.collection is not None else []

    # --- commands ---------------------------------------------------------------------

    def _command(self, w: list[str]) -> tuple[list[str], str]:
        name = " ".join(w[:2]) if w[0] in ("cal", "config") and len(w) > 1 else w[0]
        if w[0] == "config":
            return self._config(w[1:])
        handler = {
            "ping": lambda a: ([], "ok pong"),
            "info": self._info,
            "cal start": self._cal_start,
            "cal status": self._cal_status,
            "cal stop": self._cal_stop,
            "cal save": self._cal_save,
            "cal load": self._cal_load,
            "cal clear": self._cal_clear,
            "cal get": self._cal_get,
            "cal set": self._cal_set,
            "cal sums": self._cal_sums,
            "feed": self._feed,
            "stream": self._stream,
            "stop": self._stop_stream,
        }.get(name)
        if handler is None:
            raise _Refused("unknown_command")
        return handler(w[2:] if name.startswith("cal ") else w[1:])

    def _info(self, a: list[str]) -> tuple[list[str], str]:
        s = self.settings
        sensor = "ok addr=0x1d id=0x49" if self.sensor_ok else "no_device addr=0x00 id=0x00"
        active = self.active.fields(self.active_saved) if self.active else "model=identity"
        stored = self.stored.fields(True) if self.stored else "none"
        odr = ODR_TEXT[s["mag_odr"]]
        return [
            f"* fw {VERSION}",
            f"* proto {self.proto}",
            f"* board {self.board}",
            *([] if self.als is None else [f"* fit als={'on' if self.als else 'off'}"]),
            f"* sensor {sensor}",
            f"* mag fs={s['mag_fs']} odr={odr} sens={SENS_MGAUSS[s['mag_fs']]:.3f}",
            f"* accel fs={s['accel_fs']} odr={odr}",
            f"* cal active {active}",
            f"* cal stored {stored}",
        ], "ok"

    def _config(self, a: list[str]) -> tuple[list[str], str]:
        if not a:
            return [f"* {k} {v}" for k, v in self.settings.items()], "ok"
        if len(a) != 2 or a[0] not in SETTINGS or not a[1].isdigit():
            raise _Refused("bad_args")
        if int(a[1]) not in SETTINGS[a[0]]:
            raise _Refused("bad_args")
        self.settings[a[0]] = int(a[1])
        return [], f"ok {a[0]}={a[1]}"

    def _cal_start(self, a: list[str]) -> tuple[list[str], str]:
        model, target, source = "auto", 0, "sensor"
        if a and a[0] in ("auto", *MODELS):
            model = a.pop(0)
        if a and a[0].isdigit():
            target = int(a.pop(0))
        if a and a[0] == "host":
            source = a.pop(0)
        if a or target > 65535:
            raise _Refused("bad_args")
        if self.collection is not None:
            raise _Refused("busy")
        if source == "sensor" and not self.sensor_ok:
            raise _Refused("sensor")
        self.collection = Collection(model, target, source, self.settings["mag_fs"])
        self.state = "collecting"
        self._next_progress_ms = self.now_ms() + PROGRESS_MS
        return [], f"ok collecting model={model} target={target} source={source}"

    def _cal_status(self, a: list[str]) -> tuple[list[str], str]:
        n = len(self._samples()) if self.collection else self.last_sums.n
        model = self.collection.model if self.collection else "auto"
        return [], f"ok state={self.state} n={n} cov=0.5000 res=- model={model} gated=0"

    def _solve(self) -> tuple[Collection, FitResult]:
        c = self.collection
        assert c is not None
        self.collection = None
        self.last_sums = moments.moment_sums(np.array(c.samples, dtype=int).reshape(-1, 3))
        samples = np.array(c.samples, dtype=int).reshape(-1, 3)
        result = reference_fit(samples, c.model, bool(self.als))  # what verify expects
        self.state = "done" if result.ok else "failed"
        return c, result

    def _accept(self, c: Collection, result: FitResult) -> None:
        self.active = Cal(
            result.model,
            [float(v) for v in result.a_inv.reshape(9)],
            [float(v) for v in result.b],
            float(result.field),
            c.fs,
            "board",
            result.n,
            float(result.residual_rms),
            float(result.coverage),
        )
        self.active_saved = False
        if self.settings["autosave"]:
            self._save()

    def _result_fields(self, c: Collection, r: FitResult) -> str:
        text = f"model={r.model} n={r.n}"
        if r.ok:
            ut = r.field * SENS_MGAUSS[c.fs] * 0.1
            text += f" field={sci(r.field)} field_uT={ut:.3f} res={sci(r.residual_rms)}"
            text += f" cov={r.coverage:.4f} perr={r.error_deg:.2f}"
        return text + f" fs={c.fs}"

    def _used(self, c: Collection) -> bool:
        """Does this collection's fit become the calibration in use? Not a host one."""
        return c.source != "host" or self.host_replaces

    def _finish_event(self) -> None:
        c, r = self._solve()
        if not r.ok:
            self.send(f"! cal failed status={r.status} {self._result_fields(c, r)}")
            return
        if not self._used(c):
            self.send(f"! cal done status=ok {self._result_fields(c, r)} source=host")
            return
        self._accept(c, r)
        saved = f"saved=yes seq={self.seq()}" if self.active_saved else "saved=no"
        self.send(f"! cal done status=ok {self._result_fields(c, r)} {saved}")

    def seq(self) -> int:
        return self.stored.seq if self.stored else 0

    def _cal_stop(self, a: list[str]) -> tuple[list[str], str]:
        if self.collection is None:
            raise _Refused("not_collecting")
        c, r = self._solve()
        data = [f"* result status={r.status} {self._result_fields(c, r)}"]
        if not r.ok:
            return data, f"err {r.status} {Status[r.status.upper()].message}"
        data[0] += f" branch={r.branch} reason={r.reason}"
        data.append("* A_inv " + " ".join(sci(v) for v in r.a_inv.reshape(9)))
        data.append("* b " + " ".join(sci(v) for v in r.b))
        if r.reason == "bic":
            res = r.model_residuals
            data.append(
                f"* residuals sphere={sci(res['sphere'])} axis={sci(res['axis'])} "
                f"full={sci(res['full'])}"
            )
        if not self._used(c):
            return data, f"ok model={r.model} source=host"
        self._accept(c, r)
        saved = f"saved=yes seq={self.seq()}" if self.active_saved else "saved=no"
        return data, f"ok model={r.model} {saved}"

    def _save(self) -> None:
        assert self.active is not None
        self.active.seq = self.seq() + 1
        self.stored = replace(self.active)
        self.active_saved = True

    def _cal_save(self, a: list[str]) -> tuple[list[str], str]:
        if self.active is None or self.active_saved:
            raise _Refused("nothing_to_save")
        self._save()
        return [], f"ok saved seq={self.seq()}"

    def _cal_load(self, a: list[str]) -> tuple[list[str], str]:
        if self.stored is None:
            raise _Refused("none_stored")
        self.active = replace(self.stored)
        self.active_saved = True
        return [], f"ok loaded seq={self.seq()}"

    def _cal_clear(self, a: list[str]) -> tuple[list[str], str]:
        self.stored = None
        self.active = None
        self.active_saved = False
        if self.stream is not None and self.stream[0] != "raw":
            self.stream = None
        return [], "ok cleared"

    def _cal_get(self, a: list[str]) -> tuple[list[str], str]:
        cal = self.active
        a_inv = cal.a_inv if cal else [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]
        b = cal.b if cal else [0.0, 0.0, 0.0]
        head = cal.fields(self.active_saved) if cal else "model=identity"
        return [
            f"* cal active {head}",
            "* A_inv " + " ".join(sci(v) for v in a_inv),
            "* b " + " ".join(sci(v) for v in b),
        ], "ok"

    def _cal_set(self, a: list[str]) -> tuple[list[str], str]:
        if len(a) != 12 or a[0] not in MODELS or a[1] not in ("2", "4", "8", "12"):
            raise _Refused("bad_args")
        try:
            v = [float(x) for x in a[2:]]
        except ValueError:
            raise _Refused("bad_args") from None
        if not np.all(np.isfinite(v)):
            raise _Refused("bad_args")
        if not 100.0 <= v[9] <= 40000.0:
            return [], "err invalid_cal field_range field outside the plausible range"
        up = [0, 1, 2, 1, 3, 4, 2, 4, 5]
        self.active = Cal(a[0], [v[i] for i in up], v[6:9], v[9], int(a[1]), "host")
        self.active_saved = False
        return [], "ok set"

    def _cal_sums(self, a: list[str]) -> tuple[list[str], str]:
        sums = self.last_sums
        if self.collection is not None:
            sums = moments.moment_sums(np.array(self.collection.samples, dtype=int).reshape(-1, 3))
        values = list(sums.sums)
        if self.corrupt_sum is not None:
            values[self.corrupt_sum] += 1
        return [f"* S {i} {v}" for i, v in enumerate(values)], f"ok n={sums.n}"

    def _feed(self, a: list[str]) -> tuple[list[str], str]:
        try:
            xyz = [int(v) for v in a]
        except ValueError:
            raise _Refused("bad_args") from None
        if len(xyz) != 3 or not all(-32768 <= v <= 32767 for v in xyz):
            raise _Refused("bad_args")
        c = self.collection
        if c is None or c.source != "host":
            raise _Refused("not_collecting")
        c.samples.append((xyz[0], xyz[1], xyz[2]))
        self._finish_after_reply = bool(c.target and len(c.samples) >= c.target)
        return [], f"ok n={len(c.samples)}"

    def _stream(self, a: list[str]) -> tuple[list[str], str]:
        odr = self.settings["mag_odr"]
        if not a or len(a) > 2 or a[0] not in ("raw", "cal", "unit", "heading"):
            raise _Refused("bad_args")
        rate = min(10, odr)
        if len(a) == 2:
            if not a[1].isdigit() or not 1 <= int(a[1]) <= odr:
                raise _Refused("bad_args")
            rate = int(a[1])
        if a[0] != "raw" and self.active is None:
            raise _Refused("no_cal")
        if not self.sensor_ok:
            raise _Refused("sensor")
        self.stream = (a[0], rate)
        self._next_stream_ms = 0.0
        return [], f"ok streaming kind={a[0]} rate={rate}"

    def _stop_stream(self, a: list[str]) -> tuple[list[str], str]:
        self.stream = None
        return [], "ok stopped"


# ---- for the tests ---------------------------------------------------------------------


def fitted_cal(samples: np.ndarray | None = None, source: str = "board", seq: int = 0) -> Cal:
    """The reference calibration of (default) samples, as the fake keeps one."""
    mag = (default_samples() if samples is None else samples)[:, :3].astype(float)
    r = reference.fit(mag, "full")
    return Cal(
        r.model,
        [float(v) for v in r.a_inv.reshape(9)],
        [float(v) for v in r.b],
        float(r.field),
        2,
        source,
        r.n,
        float(r.residual_rms),
        float(r.coverage),
        seq,
    )


IRONFIT = Path(sys.executable).with_name("ironfit")  # the venv's console script


def start_cli(*args: str, cwd: Path) -> subprocess.Popen[str]:
    """`ironfit ARGS...` running in the background (to interrupt it)."""
    return subprocess.Popen(
        [str(IRONFIT), *map(str, args)],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def interrupt(
    proc: subprocess.Popen[str], after: Callable[[], bool], timeout: float = 20.0
) -> tuple[int, str, str]:
    """Ctrl-C (SIGINT) once after() is true; the exit code, stdout and stderr."""
    deadline = time.monotonic() + timeout
    while not after():
        if time.monotonic() > deadline or proc.poll() is not None:
            proc.kill()
            out, err = proc.communicate()
            raise AssertionError(f"never ready to interrupt; stderr: {err}")
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err
