"""SIGINT, SIGTERM and SIGHUP as a request to stop, handled by the node's own thread in its own order.

rclpy's default handlers shut the context down from a native thread the moment a signal arrives, while the
node's thread may be in the middle of a callback: a publication then fails ("publisher's context is
invalid"), and the node can no longer command anything on its way out. ``StopRequest`` takes the two signals
over instead (``rclpy.init(signal_handler_options=NO)``): a signal only records that a stop was asked and
wakes the node's rcl wait (a guard condition triggered by a relay thread that reads the signal wake-up
pipe), so the node leaves its loop between callbacks, publishes what it must, waits for its subscribers'
acknowledgements and destroys its entities while the context is still valid; ``rclpy.shutdown`` comes last.

SIGHUP is a stop too: a terminal or an ssh session that goes away sends it to the nodes started from it, and its
default action would end the process at once, the coupling left at the last command. A process started to
ignore it (``nohup``) keeps ignoring it.
"""

from __future__ import annotations

import os
import signal
import threading

from rclpy.executors import ExternalShutdownException

from gyropto_ros.io.processes import take_signals

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_WAKE = b"\0"  # written by ``close`` to end the relay thread (no signal has number 0)


class StopRequested(ExternalShutdownException):
    """Raised out of a node's loop when SIGINT, SIGTERM or SIGHUP asked it to stop."""


class StopRequest:
    """Records SIGINT/SIGTERM/SIGHUP (from construction on, in the main thread) and wakes rcl waits on them.

    ``signal_name`` is the first signal received ("SIGINT", "SIGTERM", "SIGHUP") or None; ``guard`` (after
    ``attach(context)``) is the rclpy GuardCondition to add to a wait set; ``check()`` raises StopRequested
    once a signal came."""

    def __init__(self):
        self.signal_name: str | None = None
        self.guard = None
        self._closing = False
        self._relay: threading.Thread | None = None
        self._read_fd, self._write_fd = os.pipe()
        os.set_blocking(self._write_fd, False)
        self._previous = take_signals(SIGNALS, self._on_signal)  # a SIGHUP ignored under nohup stays ignored
        self._previous_wakeup = signal.set_wakeup_fd(self._write_fd, warn_on_full_buffer=False)

    @property
    def requested(self) -> bool:
        return self.signal_name is not None

    def check(self) -> None:
        if self.signal_name is not None:
            raise StopRequested(self.signal_name)

    def _on_signal(self, signum, frame) -> None:  # the Python-level handler: main thread, between bytecodes
        self._note(signum)

    def _note(self, signum: int) -> None:
        if self.signal_name is None and signum in SIGNALS:
            self.signal_name = signal.Signals(signum).name

    def attach(self, context) -> None:
        """Create the guard condition in ``context`` and start the relay that triggers it on a signal."""
        from rclpy.guard_condition import GuardCondition

        self.guard = GuardCondition(callback=None, callback_group=None, context=context)
        self._relay = threading.Thread(target=self._relay_signals, name="stop-signal relay", daemon=True)
        self._relay.start()
        if self.requested:  # a signal during start-up: wake the first wait at once
            self.guard.trigger()

    def _relay_signals(self) -> None:
        """Python's C-level handler writes each signal's number to the wake-up pipe at once, even while the
        main thread is blocked in an rcl wait; this thread turns that into a guard-condition trigger."""
        while True:
            data = os.read(self._read_fd, 64)
            if self._closing:
                return
            for signum in data:
                self._note(signum)
            if self.requested:
                self.guard.trigger()

    def close(self, restore: bool = True) -> None:
        """Stop the relay and destroy the guard condition (before the context shuts down). ``restore`` puts
        the previous signal handlers back; a node's ``main`` (``restore`` False) ignores the signals from
        here to the process's end instead: a second signal during the last teardown (a launch's SIGTERM after
        its SIGINT) then neither raises KeyboardInterrupt nor kills an exit that already did what it must
        (Python's finalization resets its own handlers to the default, never SIG_IGN)."""
        if self._relay is not None:
            self._closing = True
            os.write(self._write_fd, _WAKE)
            self._relay.join(timeout=1.0)
            self._relay = None
        if self.guard is not None:
            self.guard.destroy()
            self.guard = None
        signal.set_wakeup_fd(self._previous_wakeup)
        for s, handler in self._previous.items():
            signal.signal(s, handler if restore else signal.SIG_IGN)
        os.close(self._read_fd)
        os.close(self._write_fd)
