"""SIGINT and SIGTERM as a stop request: finish the work in hand, then exit 0.

``timeout``, systemd, docker and ``ros2 launch`` stop a process with SIGTERM, a terminal with
SIGINT. Python's defaults (a ``KeyboardInterrupt`` wherever the main thread happens to be, or
death without cleanup) leave recordings without their summary. Inside :class:`StopSignal`, the
first of these signals only sets a flag that the command's loop checks, and writes one line to
stderr; a second one gets the signal's default action (for a stuck process).

Use it around the loop, in the main thread::

    with StopSignal('hqp-dmp record') as stop:
        while not stop.requested:
            executor.spin_once(timeout_sec=0.1)

rclpy installs its own handlers, which shut the context down under running callbacks, when the
default context is initialised: pass ``signal_handler_options=SignalHandlerOptions.NO`` to
``rclpy.init`` so that the stop is this module's (contexts of their own get none anyway).
"""

import os
import signal
import sys
import threading
from types import FrameType
from typing import Callable, Iterable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignal:
    """Context manager turning stop signals into :attr:`requested`.

    Args:
        program: Name at the start of the one-line message (``hqp-dmp run``).
        signals: The signals to catch.
        on_stop: Called (from the signal handler, main thread) after the first signal.
    """

    def __init__(self, program: str, signals: Iterable[int] = STOP_SIGNALS,
                 on_stop: Callable[[], None] | None = None) -> None:
        self.program = program
        self.signals = tuple(signals)
        self.on_stop = on_stop
        self.event = threading.Event()
        self.signal_name: str | None = None
        self._previous: dict[int, object] = {}

    @property
    def requested(self) -> bool:
        """Whether a stop signal arrived."""
        return self.event.is_set()

    def __enter__(self) -> 'StopSignal':
        """Install the handlers (main thread only, as Python requires)."""
        for signum in self.signals:
            self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc_info: object) -> None:
        """Restore the previous handlers."""
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous.clear()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.event.is_set():
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        self.signal_name = signal.Signals(signum).name
        self.event.set()
        # os.write, not print: a handler may interrupt a print in progress on the same stream.
        line = f'{self.program}: {self.signal_name} received, stopping and finishing the files\n'
        try:
            os.write(sys.stderr.fileno(), line.encode())
        except (OSError, ValueError):
            pass
        if self.on_stop is not None:
            self.on_stop()
