"""One platform move running in a worker thread while the controller stores a view.

The controller starts the move to the next angle as soon as a view's capture and checks
are over, writes the view during the motion, and only then waits for the platform to
arrive (docs/performance.md, sixth pass): the writing costs no time of its own. Whatever the
move raised (a DeviceError, or KeyboardInterrupt from a stand-in platform) is raised again
in the controller's thread by `wait`, so errors surface as they did when the move ran
there. A Ctrl-C reaches the controller's thread (signals always do), which then stops
the platform (`Platform.stop` is safe from any thread) and lets the worker end.
"""

from __future__ import annotations

import logging
import threading
import time

from drivers.protocols import Platform

log = logging.getLogger(__name__)


class MotionInBackground:
    """`platform.move_to(angle_rad)` in a daemon thread, started at construction."""

    def __init__(self, platform: Platform, angle_rad: float) -> None:
        self.angle_rad = angle_rad
        self._platform = platform
        self._error: BaseException | None = None
        self.started = time.perf_counter()
        self.ended: float | None = None
        self._thread = threading.Thread(target=self._run, name="platform-move", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            self._platform.move_to(self.angle_rad)
        except BaseException as exc:  # handed to the controller's thread by wait()
            self._error = exc
        finally:
            self.ended = time.perf_counter()

    def wait(self) -> float:
        """Block until the move is over (a signal still interrupts the wait); raise what
        move_to raised, else return how long the move took, seconds."""
        self._thread.join()
        if self._error is not None:
            raise self._error
        assert self.ended is not None
        return self.ended - self.started

    def wait_quietly(self, timeout_s: float) -> None:
        """After a stop(): let the worker leave move_to before the platform is closed;
        what it raised is the expected fallout of the stop, logged only."""
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            log.warning("the platform move did not end within %.1f s of the stop", timeout_s)
        elif self._error is not None:
            log.info("the move under way ended with: %s", self._error)
