"""What the GRBL emulator needs to read lines as GRBL 1.1 does: its settings table and a
G-code word parser that answers the same error codes."""

from __future__ import annotations

import re
from dataclasses import dataclass

# Settings GRBL prints with three decimals; the others are integers.
FLOAT_SETTINGS = frozenset({11, 12, 24, 25, 27, *range(100, 106), *range(110, 116),
                            *range(120, 126), *range(130, 136)})
_NUMBER_RE = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)")
_COMMENT_RE = re.compile(r"\([^)]*\)")

# error codes, as GRBL answers them
E_LETTER, E_NUMBER, E_DOLLAR, E_NEGATIVE, E_DISABLED = 1, 2, 3, 4, 5
E_NOT_IDLE, E_LOCKED, E_SOFT_LIMIT_NEEDS_HOMING, E_OVERFLOW = 8, 9, 10, 11
E_TRAVEL_EXCEEDED = 15
E_UNSUPPORTED, E_MODAL, E_FEED, E_REPEATED, E_NO_P = 20, 21, 22, 25, 28


def default_settings(
    axes: str, steps_per_degree: float, rate: float, accel: float, homing: bool
) -> dict[int, float]:
    """GRBL 1.1h defaults, with a turntable on every axis ($100-$10n, $110-, $120-, $130-)."""
    table: dict[int, float] = {
        0: 10, 1: 25, 2: 0, 3: 0, 4: 0, 5: 0, 6: 0, 10: 1, 11: 0.010, 12: 0.002, 13: 0,
        20: 0, 21: 0, 22: 1 if homing else 0, 23: 0, 24: 25.0, 25: 500.0, 26: 250, 27: 1.0,
        30: 1000, 31: 0, 32: 0,
    }
    for i in range(max(4, len(axes))):
        table[100 + i] = steps_per_degree
        table[110 + i] = rate
        table[120 + i] = accel
        table[130 + i] = 360.0
    return table


def format_setting(key: int, value: float) -> str:
    return f"${key}={value:.3f}" if key in FLOAT_SETTINGS else f"${key}={int(value)}"


class GcodeError(Exception):
    """A line GRBL would refuse; `code` is its error:N."""

    def __init__(self, code: int) -> None:
        super().__init__(f"error:{code}")
        self.code = code


@dataclass(frozen=True)
class Block:
    """One parsed G-code line: G/M codes and the value words."""

    g_codes: tuple[float, ...]
    m_codes: tuple[float, ...]
    words: dict[str, float]


def clean_line(line: str) -> str:
    """Upper case, comments and spaces removed, as GRBL's line reader does."""
    line = _COMMENT_RE.sub("", line).split(";", 1)[0]
    return "".join(line.split()).upper()


def parse_block(line: str, axes: str) -> Block:
    """Words of a cleaned line; raises GcodeError with GRBL's codes."""
    g_codes: list[float] = []
    m_codes: list[float] = []
    words: dict[str, float] = {}
    i = 0
    while i < len(line):
        letter = line[i]
        if not letter.isalpha():
            raise GcodeError(E_LETTER)
        match = _NUMBER_RE.match(line, i + 1)
        if match is None:
            raise GcodeError(E_NUMBER)
        value = float(match.group(0))
        i = match.end()
        if letter == "G":
            g_codes.append(value)
        elif letter == "M":
            m_codes.append(value)
        elif letter in axes or letter in "FLPNST":
            if letter in words:
                raise GcodeError(E_REPEATED)
            words[letter] = value
        else:
            raise GcodeError(E_UNSUPPORTED)
    return Block(tuple(g_codes), tuple(m_codes), words)
