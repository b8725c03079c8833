"""Time GrblPlatform.stop() after a limit alarm, and during an ordinary move, on the GRBL
emulator over a real pseudo-terminal (in-process figures, wall clock).

    .venv/bin/python benchmarks/grbl_stop.py [--repeat 5]

After ALARM:1/2 real GRBL answers no status query until it is reset (protocol.c, the
critical-event loop), so stop() must reset at once. Target (issue 9): <= 0.5 s.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import statistics
import threading
import time

from drivers.errors import GrblAlarm
from drivers.grbl.platform import GrblPlatform, GrblPlatformSettings
from drivers.sim.grbl_emulator import Fault, GrblEmulator

TARGET_S = 0.5
_SLOW = {"max_rate_deg_per_min": 3000.0, "accel_deg_per_s2": 3000.0}


def _stop_after_alarm() -> float:
    with GrblEmulator(**_SLOW) as board:  # type: ignore[arg-type]
        platform = GrblPlatform(GrblPlatformSettings(port=board.port))
        platform.connect()
        threading.Timer(0.2, board.inject, (Fault.HARD_LIMIT_ALARM,)).start()
        with contextlib.suppress(GrblAlarm):
            platform.move_to(math.radians(90.0))
        started = time.monotonic()
        platform.stop()
        elapsed = time.monotonic() - started
        platform.close()
        return elapsed


def _stop_during_move() -> float:
    with GrblEmulator(**_SLOW) as board:  # type: ignore[arg-type]
        platform = GrblPlatform(GrblPlatformSettings(port=board.port))
        platform.connect()
        mover = threading.Thread(target=lambda: _ignore(platform.move_to, math.radians(90.0)))
        mover.start()
        time.sleep(0.3)
        started = time.monotonic()
        platform.stop()
        elapsed = time.monotonic() - started
        mover.join()
        platform.close()
        return elapsed


def _ignore(call: object, *args: object) -> None:
    with contextlib.suppress(Exception):  # the interrupted move raises; only stop() is timed
        call(*args)  # type: ignore[operator]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    after_alarm = [_stop_after_alarm() for _ in range(args.repeat)]
    during_move = [_stop_during_move() for _ in range(args.repeat)]
    for name, values in (("stop after ALARM:1", after_alarm),
                         ("stop during a 50 deg/s move", during_move)):
        print(f"{name}: median {statistics.median(values):.3f} s, "
              f"max {max(values):.3f} s over {len(values)} runs (in-process)")
    worst = max(after_alarm)
    print(f"target <= {TARGET_S} s after a limit alarm: {'met' if worst <= TARGET_S else 'MISSED'}")


if __name__ == "__main__":
    main()
