"""Where a recording's gripper signal comes from: a serial line, the keyboard, or a file.

Each source calls ``emit(timestamp_s, width_m)`` for every sample from ``start`` until ``stop``.
Serial and keyboard samples are stamped with the host clock (``time.time()``, seconds since the Unix
epoch), which is the clock of librealsense frames in its ``global_time`` domain; a file's samples keep
its own timestamps, which must be on the recording's clock.

- ``serial:PORT[@BAUD]``: one number per line (the trigger's reading); ``width = offset + scale · value``
  (``--gripper-map OFFSET,SCALE``; default: the number is the width in metres). Unparsable lines are
  counted, not fatal.
- ``keyboard``: the space bar toggles between the open and closed widths (a step: the old width is
  emitted 1 ms before the new one); the gripper starts open.
- ``file:PATH``: a ``gripper.csv`` (``timestamp_s,width_m``) emitted whole at start.
"""

from __future__ import annotations

import abc
import dataclasses
import os
import select
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from schemas.errors import InputError
from umigen.io.csv_tables import read_numeric_csv

Emit = Callable[[float, float], None]
OPEN_WIDTH_M, CLOSED_WIDTH_M = 0.085, 0.0
STEP_S = 0.001


@dataclasses.dataclass(frozen=True)
class Mapping:
    """``width_m = offset + scale · reading``."""

    offset: float = 0.0
    scale: float = 1.0

    @classmethod
    def parse(cls, text: str | None) -> Mapping:
        if not text:
            return cls()
        try:
            offset, scale = (float(v) for v in text.split(","))
        except ValueError:
            raise InputError(
                "<command line>", "--gripper-map", f"expected OFFSET,SCALE, got {text!r}"
            ) from None
        return cls(offset, scale)


class _Reader(abc.ABC):
    """A daemon thread reading until ``stop``."""

    def __init__(self) -> None:
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.samples = 0
        self.bad_lines = 0

    def start(self, emit: Emit) -> None:
        self._thread = threading.Thread(target=self._run, args=(emit,), daemon=True, name=type(self).__name__)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    @abc.abstractmethod
    def _run(self, emit: Emit) -> None:
        """Read samples, calling ``emit`` for each, until ``self._stop`` is set."""


class SerialGripper(_Reader):
    """Lines of numbers from a serial port (pyserial)."""

    def __init__(self, port: str, baud: int = 115200, mapping: Mapping = Mapping()) -> None:
        super().__init__()
        import serial

        try:
            self.port = serial.Serial(port, baud, timeout=0.05)
        except (serial.SerialException, OSError) as err:
            raise InputError(port, "--gripper", f"cannot open the serial port ({err})") from None
        self.mapping = mapping

    def _run(self, emit: Emit) -> None:
        buffer = b""
        while not self._stop.is_set():
            buffer += self.port.read(256)
            *lines, buffer = buffer.split(b"\n")
            for line in lines:
                now = time.time()
                try:
                    value = float(line.strip())
                except ValueError:
                    self.bad_lines += 1
                    continue
                self.samples += 1
                emit(now, self.mapping.offset + self.mapping.scale * value)

    def stop(self) -> None:
        super().stop()
        self.port.close()


class KeyboardGripper(_Reader):
    """The space bar toggles open / closed, read from ``stream`` (a terminal: raw, unbuffered)."""

    def __init__(self, stream=None, open_m: float = OPEN_WIDTH_M, closed_m: float = CLOSED_WIDTH_M) -> None:
        super().__init__()
        self.stream = stream if stream is not None else sys.stdin
        self.widths = (open_m, closed_m)
        self.closed = False

    def _run(self, emit: Emit) -> None:
        fd = self.stream.fileno()
        restore = _cbreak(fd)
        emit(time.time(), self.widths[0])
        try:
            while not self._stop.is_set():
                ready, _, _ = select.select([fd], [], [], 0.05)
                if not ready:
                    continue
                key = os.read(fd, 1)
                if not key:
                    return
                if key == b" ":
                    now = time.time()
                    emit(now - STEP_S, self.widths[self.closed])
                    self.closed = not self.closed
                    emit(now, self.widths[self.closed])
                    self.samples += 1
        finally:
            emit(time.time(), self.widths[self.closed])
            restore()


def _cbreak(fd: int) -> Callable[[], None]:
    """Put a terminal into cbreak mode (keys arrive at once, unechoed); returns how to restore it."""
    if not os.isatty(fd):
        return lambda: None
    import termios
    import tty

    saved = termios.tcgetattr(fd)
    tty.setcbreak(fd)
    return lambda: termios.tcsetattr(fd, termios.TCSADRAIN, saved)


class FileGripper:
    """A ``gripper.csv`` on the recording's clock."""

    def __init__(self, path: Path) -> None:
        self.table = read_numeric_csv(Path(path), ("timestamp_s", "width_m"))
        self.samples = len(self.table)
        self.bad_lines = 0

    def start(self, emit: Emit) -> None:
        for t, width in self.table:
            emit(float(t), float(width))

    def stop(self) -> None:
        pass


def gripper_source(spec: str, mapping: Mapping = Mapping()) -> SerialGripper | KeyboardGripper | FileGripper:
    """The source named by ``spec``: ``serial:PORT[@BAUD]``, ``keyboard`` or ``file:PATH``."""
    kind, _, rest = spec.partition(":")
    if kind == "serial" and rest:
        port, _, baud = rest.partition("@")
        if baud and not baud.isdigit():
            raise InputError("<command line>", "--gripper", f"baud rate must be a number, got {baud!r}")
        return SerialGripper(port, int(baud or 115200), mapping)
    if kind == "keyboard" and not rest:
        return KeyboardGripper()
    if kind == "file" and rest:
        return FileGripper(Path(rest))
    raise InputError(
        "<command line>", "--gripper", f"expected serial:PORT[@BAUD], keyboard or file:PATH, got {spec!r}"
    )
