"""A GRBL 1.1h board on a real pseudo-terminal, for tests and `--sim` runs.

`start()` returns the slave's device path; pyserial opens it like a USB port (locks and
disconnect errors included) while a thread on the master side plays the firmware
(drivers/sim/grbl_emulator_firmware.py). The thread moves the SimRig's motor as the axis
turns, so the simulated camera renders from the angle the stepper really reached.
Faults can be injected to test the driver's error paths.

The master is only ever read and closed by the emulator's own thread (a reader blocked on
it is not woken by a close from elsewhere): stop() and disconnects are requests the thread
acts on within one tick.
"""

from __future__ import annotations

import logging
import os
import select
import threading
import time
import tty
from dataclasses import dataclass
from enum import Enum
from types import TracebackType

from drivers.grbl.transport import SerialTransport
from drivers.sim.grbl_emulator_firmware import GrblFirmware
from drivers.sim.rig import SimRig

log = logging.getLogger(__name__)


class Fault(Enum):
    """Faults the emulated board can be told to produce."""

    HARD_LIMIT_ALARM = "hard-limit-alarm"  # ALARM:1 now, [MSG:Reset to continue]
    GARBLE_NEXT_LINE = "garble-next-line"  # the next line sent is corrupted
    SILENCE = "silence"  # stop answering anything (clear_faults() ends it)
    DISCONNECT = "disconnect"  # close the master now: the driver's reads/writes fail


@dataclass(frozen=True)
class DisconnectAfter:
    """Disconnect once the next move has travelled `degrees` on the platform axis."""

    degrees: float


class GrblEmulator:
    """GRBL 1.1h with a turntable on `axis`, served on a pseudo-terminal.

    Speeds are the firmware's $110 (deg/min) and $120 (deg/s^2); tests pass high values
    so moves take milliseconds.
    """

    def __init__(
        self, rig: SimRig | None = None, axis: str = "X", steps_per_degree: float = 8.889,
        max_rate_deg_per_min: float = 3600.0, accel_deg_per_s2: float = 120.0,
        homing_enabled: bool = False, tick_s: float = 0.003, boot_delay_s: float = 0.0,
        firmware_version: str = "1.1h",
    ) -> None:
        self._firmware = GrblFirmware(
            self._emit, axis, steps_per_degree, max_rate_deg_per_min, accel_deg_per_s2,
            homing_enabled, firmware_version,
        )
        self._rig = rig
        self._rig_last: tuple[float, bool] | None = None
        self._tick_s = tick_s
        self._lock = threading.RLock()
        self._stop_requested = threading.Event()
        self._thread: threading.Thread | None = None
        self._master = self._slave = -1
        self._path = ""
        self._silent = self._garble = self._disconnect_now = False
        # An Arduino resets when its port opens: the bootloader ignores input for a moment,
        # then GRBL boots and prints its banner unasked.
        self._boot_delay_s = boot_delay_s
        self._boot_at: float | None = None
        self._power_up_pending = False

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> str:
        """Open the pseudo-terminal and power the board up; returns the slave's path."""
        with self._lock:
            if self._thread is not None:
                return self._path
            self._master, self._slave = os.openpty()
            tty.setraw(self._slave)
            os.set_blocking(self._master, False)
            self._path = os.ttyname(self._slave)
            if self._boot_delay_s > 0:
                self._boot_at = time.monotonic() + self._boot_delay_s
            else:
                self._firmware.boot()
            self._update_rig()
            self._thread = threading.Thread(target=self._run, name="grbl-emulator", daemon=True)
            self._thread.start()
            return self._path

    def power_cycle(self, boot_delay_s: float | None = None) -> None:
        """Reset the board as an Arduino does when its port is opened (DTR): the bootloader
        swallows input for `boot_delay_s` (default: the constructor's), then GRBL powers
        up (position zeroed, locked if homing is enabled) and prints its banner."""
        delay = self._boot_delay_s if boot_delay_s is None else boot_delay_s
        with self._lock:
            self._firmware.halt()
            self._boot_at = time.monotonic() + max(0.0, delay)
            self._power_up_pending = True
            self._update_rig()

    def open_port(self, port: str, baudrate: int) -> SerialTransport:
        """A GrblPlatform transport factory for a board that resets when its port opens:
        `GrblPlatform(settings, transport_factory=emulator.open_port)`."""
        transport = SerialTransport(port, baudrate)
        self.power_cycle()
        return transport

    def stop(self) -> None:
        """Stop the firmware thread and close the pseudo-terminal; safe to call twice."""
        self._stop_requested.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with self._lock:
            for name in ("_master", "_slave"):
                fd = getattr(self, name)
                if fd >= 0:
                    os.close(fd)
                    setattr(self, name, -1)

    def __enter__(self) -> GrblEmulator:
        self.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # -- faults ------------------------------------------------------------------------
    def inject(self, fault: Fault | DisconnectAfter) -> None:
        with self._lock:
            if isinstance(fault, DisconnectAfter):
                self._firmware.arm_tripwire(fault.degrees)
            elif fault is Fault.HARD_LIMIT_ALARM:
                self._firmware.hard_limit()
                self._update_rig()
            elif fault is Fault.GARBLE_NEXT_LINE:
                self._garble = True
            elif fault is Fault.SILENCE:
                self._silent = True
            elif fault is Fault.DISCONNECT:
                self._disconnect_now = True

    def clear_faults(self) -> None:
        """End silence, forget a pending garble or disconnect-after."""
        with self._lock:
            self._silent = self._garble = False
            self._firmware.arm_tripwire(None)

    # -- introspection (tests) ---------------------------------------------------------
    @property
    def port(self) -> str:
        return self._path

    @property
    def state(self) -> str:
        """GRBL state as a status report would give it ("Idle", "Hold:0", ...)."""
        with self._lock:
            return self._firmware.state

    @property
    def motor_deg(self) -> float:
        """Where the platform axis's stepper is, degrees (whole steps)."""
        with self._lock:
            return self._firmware.motor_deg

    @property
    def position_lost(self) -> bool:
        with self._lock:
            return self._firmware.position_lost

    @property
    def connected(self) -> bool:
        with self._lock:
            return self._master >= 0

    @property
    def received_lines(self) -> list[str]:
        """Every line received, in order (real-time bytes are not lines)."""
        with self._lock:
            return list(self._firmware.received)

    @property
    def settings(self) -> dict[int, float]:
        with self._lock:
            return dict(self._firmware.settings)

    @property
    def realtime_received(self) -> list[bytes]:
        """Every real-time byte received (`?`, `!`, 0x18 ...), in order."""
        with self._lock:
            return list(self._firmware.realtime_received)

    @property
    def work_offset(self) -> tuple[float, ...]:
        """The firmware's WCO (active coordinate system plus G92), machine units."""
        with self._lock:
            return self._firmware.modal.wco()

    def configure(self, settings: dict[int, float] | None = None,
                  startup_lines: list[str] | None = None,
                  offsets: dict[int, tuple[float, ...]] | None = None) -> None:
        """Set what a board's EEPROM would hold before the driver connects: settings,
        `$N` startup blocks, stored coordinate systems (0: G54 ... 5: G59)."""
        with self._lock:
            self._firmware.settings.update(settings or {})
            for i, line in enumerate(startup_lines or []):
                self._firmware.startup_lines[i] = line
            for index, offset in (offsets or {}).items():
                padded = tuple(offset) + (0.0,) * (len(self._firmware.axes) - len(offset))
                self._firmware.modal.coord_systems[index] = padded

    # -- the thread --------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop_requested.is_set():
            data = b""
            try:
                ready, _, _ = select.select([self._master], [], [], self._tick_s)
                if ready:
                    data = os.read(self._master, 4096)
            except BlockingIOError:
                pass
            except (OSError, ValueError) as exc:
                log.debug("emulator master: %s", exc)
                break
            with self._lock:
                if self._boot_at is not None:
                    if time.monotonic() < self._boot_at:
                        continue  # the bootloader: what arrives now is lost
                    self._boot_at = None
                    if self._power_up_pending:
                        self._power_up_pending = False
                        self._firmware.power_up()
                    else:
                        self._firmware.boot()
                    data = b""
                self._firmware.feed(data, time.monotonic())
                self._update_rig()
                if self._disconnect_now or self._firmware.tripped:
                    self._disconnect()
                    break

    def _emit(self, text: str) -> None:
        """One line to the host, GRBL style ("\\r\\n"), unless silenced or garbled."""
        if self._silent or self._master < 0:
            return
        data = text.encode("ascii") + b"\r\n"
        if self._garble and text:
            self._garble = False
            data = data[: len(data) // 2] + b"\xff\x00#" + data[len(data) // 2 + 1 :]
        try:
            while data:
                data = data[os.write(self._master, data) :]
        except OSError as exc:  # nobody reading (buffer full) or gone: dropped, as on a UART
            log.debug("emulator output dropped: %s", exc)

    def _disconnect(self) -> None:
        self._firmware.halt()  # a board that lost its USB link stops its motor
        self._update_rig()
        if self._master >= 0:
            os.close(self._master)
            self._master = -1

    def _update_rig(self) -> None:
        if self._rig is None:
            return
        now = (self._firmware.motor_deg, self._firmware.moving)
        if now != self._rig_last:
            self._rig_last = now
            self._rig.set_motor(*now)
