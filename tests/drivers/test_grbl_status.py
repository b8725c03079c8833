"""GRBL 1.1 status-report and response-line parsing, garbled lines included."""

from __future__ import annotations

import pytest

from drivers.grbl.codes import alarm_meaning, error_meaning
from drivers.grbl.protocol import LineKind, classify_line, parse_status


def test_status_with_mpos_and_optional_fields() -> None:
    report = parse_status("<Idle|MPos:90.000,0.000,-1.500|FS:0,0|WCO:0.000,0.000,0.000>")
    assert report is not None
    assert report.state == "Idle"
    assert report.base_state == "Idle"
    assert report.mpos == (90.0, 0.0, -1.5)
    assert report.wpos is None
    assert report.fields["FS"] == "0,0"
    assert report.fields["WCO"] == "0.000,0.000,0.000"


def test_status_with_wpos_and_fields_in_any_order() -> None:
    report = parse_status("<Run|WPos:1.000,2.000,3.000,4.000|Ov:100,100,100|Bf:15,128|FS:500,0>")
    assert report is not None
    assert report.mpos is None
    assert report.wpos == (1.0, 2.0, 3.0, 4.0)
    assert set(report.fields) == {"WPos", "Ov", "Bf", "FS"}


@pytest.mark.parametrize(
    "state", ["Idle", "Run", "Hold:0", "Hold:1", "Jog", "Alarm", "Door:0", "Door:3", "Check",
              "Home", "Sleep"],
)
def test_every_grbl_state_parses(state: str) -> None:
    report = parse_status(f"<{state}|MPos:0.000,0.000,0.000>")
    assert report is not None
    assert report.state == state
    assert report.base_state == state.split(":")[0]


@pytest.mark.parametrize(
    "line",
    [
        "<Idle|MPos:0.000,0.0",  # truncated
        "Idle|MPos:0.000,0.000,0.000>",  # lost its opening bracket
        "<Idel|MPos:0.000,0.000,0.000>",  # unknown state
        "<Hold:7|MPos:0.000,0.000,0.000>",  # sub-state out of range
        "<Run:1|MPos:0.000,0.000,0.000>",  # sub-state on a state that has none
        "<Idle|MPos:0.0x0,0.000,0.000>",  # corrupted number
        "<Idle|FS:0,0>",  # no position
        "<Idle|MPos:0,0,0|WPos:0,0,0>",  # two positions
        "<Idle|MPos:0,0,0|FS0,0>",  # field without a colon
        "<Idle|MPos:0,0,0|MPos:1,1,1>",  # repeated field
        "<>",
    ],
)
def test_malformed_status_is_rejected(line: str) -> None:
    assert parse_status(line) is None
    assert classify_line(line.encode()).kind is LineKind.GARBLED


@pytest.mark.parametrize(
    ("raw", "kind", "code"),
    [
        (b"ok", LineKind.OK, None),
        (b"ok\r", LineKind.OK, None),
        (b"error:22", LineKind.ERROR, 22),
        (b"ALARM:3", LineKind.ALARM, 3),
        (b"[MSG:Caution: Unlocked]", LineKind.FEEDBACK, None),
        (b"[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]", LineKind.FEEDBACK, None),
        (b"[VER:1.1h.20190825:]", LineKind.FEEDBACK, None),
        (b"$100=8.889", LineKind.SETTING, None),
        (b"$N0=", LineKind.SETTING, None),
        (b"", LineKind.EMPTY, None),
        (b"  ", LineKind.EMPTY, None),
        (b"o\xffk", LineKind.GARBLED, None),
        (b"okk", LineKind.GARBLED, None),
        (b"error:x", LineKind.GARBLED, None),
        (b"o\x00k", LineKind.GARBLED, None),
        (b"ALARM:", LineKind.GARBLED, None),
    ],
)
def test_line_classification(raw: bytes, kind: LineKind, code: int | None) -> None:
    line = classify_line(raw)
    assert line.kind is kind
    assert line.code == code


def test_banner_is_found_behind_noise() -> None:
    for raw in (b"Grbl 1.1h ['$' for help]", b"\xfe\x00Grbl 1.1f ['$' for help]",
                b"#~Grbl 1.1h ['$' for help]"):
        line = classify_line(raw)
        assert line.kind is LineKind.BANNER
        assert line.version in ("1.1h", "1.1f")


def test_status_line_is_classified_with_its_report() -> None:
    line = classify_line(b"<Hold:0|MPos:12.375,0.000,0.000|FS:0,0>")
    assert line.kind is LineKind.STATUS
    assert line.status is not None and line.status.state == "Hold:0"


def test_code_meanings_name_unknown_codes() -> None:
    assert "feed rate" in error_meaning(22)
    assert "hard limit" in alarm_meaning(1)
    assert "99" in error_meaning(99)
    assert "42" in alarm_meaning(42)
