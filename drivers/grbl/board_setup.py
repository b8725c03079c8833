"""What GrblPlatform.connect() establishes on a board before trusting it: 1.1 firmware,
the modal state its lines assume (read back with $G), and the offsets and startup blocks
the board carries (noted, not changed: moves use machine coordinates).

Each step returns the notes `station doctor` shows: what was found, what was done.
"""

from __future__ import annotations

import re

from drivers.errors import PlatformError
from drivers.grbl.protocol import GrblProtocol

MODAL_SETUP = "G21 G90 G94"  # mm, absolute, units/min: what the driver's lines assume
_GC_RE = re.compile(r"^\[GC:(.*)\]$")
_OFFSET_RE = re.compile(r"^\[(G5[4-9]|G92):([-0-9.,]+)\]$")


def refuse_old_firmware(version: str, port: str) -> None:
    if not version.startswith("1.1"):
        raise PlatformError(
            f"the board on {port} runs Grbl {version}; this driver speaks GRBL 1.1 only "
            "(0.9 reports positions and settings differently): flash GRBL 1.1h "
            "(docs/hardware.md)"
        )


def startup_block_notes(protocol: GrblProtocol) -> list[str]:
    """The `>block:ok` echoes of the handshake's reset (report.c)."""
    return [f"startup block {block!r} ran on reset ({result}); the station sets "
            f"{MODAL_SETUP} after it and before every move"
            for block, result in protocol.startup_blocks]


def establish_modal_state(
    protocol: GrblProtocol, port: str, timeout_s: float
) -> tuple[set[str], list[str]]:
    """Set mm, absolute, units/min and read the parser state back with $G: (the $G words
    now, notes)."""
    before = modal_words(protocol, port, timeout_s)
    protocol.command(MODAL_SETUP, timeout_s)
    after = modal_words(protocol, port, timeout_s)
    missing = [w for w in MODAL_SETUP.split() if w not in after]
    if missing:
        raise PlatformError(
            f"GRBL on {port} did not take {' '.join(missing)} ($G gives "
            f"{' '.join(sorted(after))}): the platform's units cannot be trusted"
        )
    notes = []
    if "G20" in before:
        notes.append("the board was in inch mode (G20); set G21 (mm)")
    if "G91" in before:
        notes.append("the board was in incremental mode (G91); set G90")
    return after, notes


def modal_words(protocol: GrblProtocol, port: str, timeout_s: float) -> set[str]:
    for line in protocol.command("$G", timeout_s):
        if (match := _GC_RE.match(line)) is not None:
            return set(match.group(1).split())
    raise PlatformError(f"GRBL on {port} answered $G without [GC:...]")


def read_offsets(
    protocol: GrblProtocol, modal: set[str], axis: str, axis_index: int, timeout_s: float
) -> list[str]:
    """Note stored work offsets (moves use G53, so they cannot shift the platform) and
    seed the protocol's WCO, so a WPos report ($10=0) gives the machine position at once
    (a report carries WCO only every 10-30 reports)."""
    offsets: dict[str, tuple[float, ...]] = {}
    for line in protocol.command("$#", timeout_s):
        if (match := _OFFSET_RE.match(line)) is not None:
            offsets[match.group(1)] = tuple(float(v) for v in match.group(2).split(","))
    notes = [
        f"work offset {name} {axis}{values[axis_index]:.3f} found on the board; left as it "
        "is: the station moves and reads in machine coordinates (G53, MPos)"
        for name, values in offsets.items()
        if len(values) > axis_index and values[axis_index] != 0.0
    ]
    active = next((w for w in modal if w.startswith("G5")), "G54")
    base, g92 = offsets.get(active), offsets.get("G92")
    if base is not None and g92 is not None and len(base) == len(g92):
        protocol.wco = tuple(a + b for a, b in zip(base, g92, strict=True))
    return notes
