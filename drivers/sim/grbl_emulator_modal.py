"""The G-code parser state of the emulated GRBL 1.1h: units, distance mode, work
coordinate systems (G54-G59, kept as in EEPROM), the G92 offset and G53 moves.

Grounded in grbl/gcode.c (gc_init, gc_execute_line: G10 L2/L20, G92/G92.1, G53, G20
MM_PER_INCH) and grbl/report.c (report_ngc_parameters, report_gcode_modes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from drivers.sim import grbl_emulator_gcode as gc

MM_PER_INCH = 25.40
N_COORD_SYSTEMS = 6  # G54..G59
E_NO_AXIS_WORDS, E_VALUE_MISSING, E_G59X, E_G53_MOTION = 26, 28, 29, 30

Vector = tuple[float, ...]


@dataclass
class ModalState:
    """What gc_init resets (everything but the stored coordinate systems)."""

    n_axes: int
    # Stored offsets survive resets and power cycles (EEPROM), G92 does not.
    coord_systems: list[Vector] = field(default_factory=list)
    g28: Vector = ()
    g30: Vector = ()
    motion: int = 0
    inches: bool = False
    absolute: bool = True
    coord_select: int = 0  # 0: G54
    feed: float = 0.0
    g92: Vector = ()

    def __post_init__(self) -> None:
        zero = (0.0,) * self.n_axes
        if not self.coord_systems:
            self.coord_systems = [zero] * N_COORD_SYSTEMS
        self.g28 = self.g28 or zero
        self.g30 = self.g30 or zero
        self.g92 = self.g92 or zero

    def reset(self) -> None:
        """gc_init: parser state back to defaults (G0 G54 G17 G21 G90 G94), G92 cleared."""
        self.motion, self.inches, self.absolute, self.coord_select = 0, False, True, 0
        self.feed = 0.0
        self.g92 = (0.0,) * self.n_axes

    def wco(self) -> Vector:
        """Work coordinate offset: active coordinate system plus G92 (report.c)."""
        system = self.coord_systems[self.coord_select]
        return tuple(a + b for a, b in zip(system, self.g92, strict=True))

    def to_mm(self, value: float) -> float:
        return value * MM_PER_INCH if self.inches else value

    def gc_report(self) -> str:
        """`$G`, as report_gcode_modes prints it."""
        return (f"[GC:G{self.motion} G{54 + self.coord_select} G17 G{20 if self.inches else 21} "
                f"G{90 if self.absolute else 91} G94 M5 M9 T0 F{self.feed:g} S0]")

    def ngc_report(self, axes_format: str = "{:.3f}") -> list[str]:
        """`$#`: stored systems, G28, G30, then the volatile G92 and TLO."""
        def fmt(v: Vector) -> str:
            return ",".join(axes_format.format(x) for x in v)

        lines = [f"[G{54 + i}:{fmt(s)}]" for i, s in enumerate(self.coord_systems)]
        lines += [f"[G28:{fmt(self.g28)}]", f"[G30:{fmt(self.g30)}]",
                  f"[G92:{fmt(self.g92)}]", "[TLO:0.000]", f"[PRB:{fmt(self.g28)}:0]"]
        return lines

    def apply_modes(self, block: gc.Block) -> None:
        """Modal words of a block that passed validation (gc_execute_line's steps 12-17)."""
        for g in block.g_codes:
            if g in (20, 21):
                self.inches = g == 20
            elif g in (90, 91):
                self.absolute = g == 90
            elif 54 <= g <= 59 and g == int(g):
                self.coord_select = int(g) - 54

    def set_coordinate_data(
        self, block: gc.Block, axes: str, machine: Vector
    ) -> None:
        """G10 L2 Pn (stored offset := value) or L20 Pn (offset so that here reads value)."""
        if "L" not in block.words or "P" not in block.words:
            raise gc.GcodeError(E_VALUE_MISSING)
        words = self._axis_words(block, axes)
        if not words:
            raise gc.GcodeError(E_NO_AXIS_WORDS)
        level, p = block.words["L"], int(block.words["P"])
        if level not in (2, 20):
            raise gc.GcodeError(gc.E_UNSUPPORTED)
        if p > N_COORD_SYSTEMS:
            raise gc.GcodeError(E_G59X)
        index = p - 1 if p > 0 else self.coord_select
        system = list(self.coord_systems[index])
        for i, value in words.items():
            # L20: WCS = MPos - G92 - WPos (gcode.c)
            system[i] = machine[i] - self.g92[i] - value if level == 20 else value
        self.coord_systems[index] = tuple(system)

    def set_g92(self, block: gc.Block, axes: str, machine: Vector) -> None:
        """G92: offset so that the current position reads the given values."""
        words = self._axis_words(block, axes)
        if not words:
            raise gc.GcodeError(E_NO_AXIS_WORDS)
        system = self.coord_systems[self.coord_select]
        offset = list(self.g92)
        for i, value in words.items():
            offset[i] = machine[i] - system[i] - value  # G92 = MPos - WCS - WPos
        self.g92 = tuple(offset)

    def target(
        self, block: gc.Block, axes: str, planned: Vector, machine_coords: bool
    ) -> Vector:
        """The machine target of a motion block: G53 ignores offsets and G91; otherwise
        absolute words add the work offset and incremental words add to the position."""
        target = list(planned)
        offset = self.wco()
        for i, value in self._axis_words(block, axes).items():
            if machine_coords:
                target[i] = value
            elif self.absolute:
                target[i] = value + offset[i]
            else:
                target[i] = planned[i] + value
        return tuple(target)

    def _axis_words(self, block: gc.Block, axes: str) -> dict[int, float]:
        return {i: self.to_mm(block.words[a]) for i, a in enumerate(axes) if a in block.words}
