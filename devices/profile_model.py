"""The machine profile as a value: :class:`Profile` (one plotter: bed, canvas, tool, feeds,
wells, pens) with its :class:`Well` and :class:`Pen`, and the choices some of its fields take.

:mod:`devices.profiles` builds them from TOML files; every other module reads them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

DIALECTS = ("grbl", "ebb", "dobot")
TRANSPORTS = ("serial",)
ORIENTATIONS = ("auto", "landscape", "portrait")


@dataclass(frozen=True)
class Well:
    """A paint well: the brush dips at (x, y) in machine mm for paint of ``colour``."""

    colour: tuple[int, int, int]
    x: float
    y: float


@dataclass(frozen=True)
class Pen:
    """A pen: ink of ``colour`` drawing lines ``width`` mm wide."""

    colour: tuple[int, int, int]
    width: float


@dataclass(frozen=True)
class Profile:
    """One machine. Lengths in mm, feeds in mm/min, accelerations in mm/s², times in s."""

    name: str
    description: str
    dialect: str
    transport: str
    baud: int
    latency: float  # s, board-to-host delay of the link (USB-serial latency timer)
    bed_width: float
    bed_height: float
    canvas: tuple[float, float, float, float]  # x, y, width, height on the bed
    margin: float
    orientation: str
    kind: str  # "pen" | "brush"
    lift: str  # "z" | "servo"
    z_up: float
    z_down: float
    servo_up: int
    servo_down: int
    dwell: float
    reversible: bool
    width_mm: tuple[float, ...]
    depth_z: tuple[float, ...]
    feed_draw: float
    feed_travel: float
    feed_z: float
    acceleration: float
    z_acceleration: float
    junction_deviation: float
    max_lines_per_second: float
    homing: bool
    tolerance: float
    min_segment: float
    join_distance: float
    reload_length: float
    dip_z: float
    rinse: tuple[float, float, float] | None
    wells: tuple[Well, ...] = field(default_factory=tuple)
    source: str = ""
    pens: tuple[Pen, ...] = (Pen((0, 0, 0), 0.5),)  # pens in plotting order (pen kinds)
    paper: tuple[int, int, int] = (255, 255, 255)
    opacity: float = 1.0  # brush: how much of the paper a fresh stroke hides (1: opaque)
    fade: float = 0.0  # brush: opacity lost by the end of reload_length of painting
    steps_per_mm: float = 80.0  # ebb: motor steps per mm of carriage travel along x or y
    z_travel: float | None = None  # Z lift: clearance height between strokes (None: z_up)
    arm: object | None = None  # dobot: the arm's workspace (devices.arm.ArmSpec)
    work_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # grbl: work zero, machine mm
    check_board: bool = True  # grbl: read $$ and $# and check them before moving
    homing_feed: float = 25.0  # grbl $24: mm/min while locating the switches
    homing_seek: float = 500.0  # grbl $25: mm/min while seeking them
    homing_pulloff: float = 1.0  # grbl $27: mm backed off the switches

    @property
    def brush_range(self) -> tuple[float, float]:
        """Narrowest and widest brush mark (mm) the depth table can make."""
        return (self.width_mm[0], self.width_mm[-1])

    def width_for_depth(self, z):
        """Brush width (mm) pressed at depth ``z`` (mm, scalar or array), the inverse of
        :meth:`depth_for_width`; 0 where the brush is above the paper (z >= 0)."""
        import numpy as np

        z = np.asarray(z, float)
        w = np.interp(z, self.depth_z[::-1], self.width_mm[::-1])
        return np.where(z < 0, w, 0.0)

    def depth_for_width(self, width_mm):
        """Z depth (mm) for a brush width (mm, scalar or array): linear in the profile's table."""
        import numpy as np

        return np.interp(width_mm, self.width_mm, self.depth_z)

    def summary(self) -> str:
        """One line for ``brushgraph profiles``."""
        tool = f"{self.kind}/{self.lift}"
        wells = f", {len(self.wells)} wells" if self.wells else ""
        if self.kind == "pen":
            wells = ", pens " + " ".join(f"{p.width:g} mm" for p in self.pens)
        return (
            f"{self.name:<14} {self.dialect:<5} {tool:<10} "
            f"bed {self.bed_width:g}x{self.bed_height:g} mm, "
            f"draw {self.feed_draw:g} mm/min{wells} — {self.description}"
        )
