"""Meanings of GRBL 1.1 `error:N` and `ALARM:N` codes, for messages an operator can act on."""

from __future__ import annotations

ERROR_MEANINGS: dict[int, str] = {
    1: "expected command letter",
    2: "bad number format",
    3: "invalid $ statement",
    4: "negative value",
    5: "setting disabled (homing not enabled, $22=0)",
    6: "step pulse too short",
    7: "EEPROM read failed",
    8: "not idle ($ commands need Idle)",
    9: "G-code locked (alarm or jog state)",
    10: "soft limits need homing enabled",
    11: "line overflow (more than 80 characters)",
    12: "step rate too high",
    13: "safety door open",
    14: "line too long for EEPROM",
    15: "jog target exceeds machine travel",
    16: "invalid jog command",
    17: "laser mode needs PWM output",
    20: "unsupported G-code or axis",
    21: "modal group violation",
    22: "undefined feed rate",
    23: "integer value required",
    24: "two commands both need axis words",
    25: "repeated word",
    26: "no axis words",
    27: "invalid line number",
    28: "missing P or L value",
    29: "G59.x work coordinate systems unsupported",
    30: "G53 needs G0 or G1",
    31: "unused axis words",
    32: "arc: no axis words in plane",
    33: "arc: invalid target",
    34: "arc: invalid radius",
    35: "arc: no offsets in plane",
    36: "unused value words",
    37: "tool length offset not on the tool axis",
    38: "tool number too big",
}

ALARM_MEANINGS: dict[int, str] = {
    1: "hard limit triggered; position lost, re-home",
    2: "soft limit: target exceeds travel; position kept",
    3: "reset during motion; position lost, re-home",
    4: "probe fail: probe not in the expected initial state",
    5: "probe fail: probe did not contact the workpiece",
    6: "homing fail: reset during the homing cycle",
    7: "homing fail: safety door opened during homing",
    8: "homing fail: pull-off did not clear the limit switch",
    9: "homing fail: limit switch not found",
    10: "homing fail: second dual-axis switch not found",
}


def error_meaning(code: int) -> str:
    """The meaning of `error:<code>`, or a placeholder naming the unknown code."""
    return ERROR_MEANINGS.get(code, f"unknown GRBL error code {code}")


def alarm_meaning(code: int) -> str:
    """The meaning of `ALARM:<code>`, or a placeholder naming the unknown code."""
    return ALARM_MEANINGS.get(code, f"unknown GRBL alarm code {code}")
