"""Machine profiles: TOML files describing a plotter (bed, canvas, tool, feeds, wells).

Profiles ship in ``devices/profiles/*.toml``; a user may also pass a path to their own file.
Every field is checked on load, and a bad one raises :class:`ProfileError` naming the file and
the field (``pen-z.toml: [feeds] draw must be a positive number, got -3``).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from devices.profile_tables import ProfileError, TableReader

PROFILE_DIR = Path(__file__).parent / "profiles"
DIALECTS = ("grbl", "ebb", "dobot")
TRANSPORTS = ("serial",)
ORIENTATIONS = ("auto", "landscape", "portrait")


@dataclass(frozen=True)
class Well:
    """A paint well: the brush dips at (x, y) in machine mm for paint of ``color``."""

    color: tuple[int, int, int]
    x: float
    y: float


@dataclass(frozen=True)
class Pen:
    """A pen: ink of ``color`` drawing lines ``width`` mm wide."""

    color: tuple[int, int, int]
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


def _rgb(r: TableReader, key: str, default=None) -> tuple[int, int, int]:
    r.read.add(key)
    if key not in r.data and default is not None:
        return default
    color = r.numbers(key)
    if len(color) != 3 or any(not 0 <= c <= 255 or c != int(c) for c in color):
        raise ProfileError(f"{r.field_name(key)} must be three integers 0-255")
    return tuple(int(c) for c in color)


def _tables(entries: list, where: str, name: str):
    """A TableReader for each entry of a ``[[name]]`` array of tables."""
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise ProfileError(f"{where}: {name} #{i + 1} must be a table")
        yield TableReader(entry, where, f"{name} #{i + 1}")


def _pens(data: dict, tool: TableReader, where: str, room: float) -> tuple[Pen, ...]:
    """The pens: ``[[pens]]`` entries, or the one pen of ``[tool] pen_width`` and
    ``pen_color``; each must fit the drawable room (mm, the canvas minus its margins)."""
    width = tool.get("pen_width", float, 0.5, positive=True)
    pens = [Pen(_rgb(tool, "pen_color", (0, 0, 0)), width)]
    raw = data.get("pens")
    if raw is not None:
        if not isinstance(raw, list) or not raw:
            raise ProfileError(f"{where}: pens must be a list of [[pens]] tables")
        pens = [
            Pen(_rgb(r, "color"), r.get("width", float, positive=True))
            for r in _tables(raw, where, "pens")
        ]
    for i, pen in enumerate(pens):
        if pen.width > room:
            raise ProfileError(
                f"{where}: pen {i + 1} ({pen.width:g} mm) is wider than the canvas room "
                f"({room:g} mm)"
            )
    return tuple(pens)


def _wells(data: dict, where: str, bed: tuple[float, float]) -> tuple[Well, ...]:
    """The ``[[wells]]`` entries; each must stand on the bed (``bed``: width, height in mm)."""
    raw = data.get("wells", []) or []
    if not isinstance(raw, list):
        raise ProfileError(f"{where}: wells must be a list of [[wells]] tables")
    wells = []
    for r in _tables(raw, where, "wells"):
        color = _rgb(r, "color")
        x, y = r.get("x", float), r.get("y", float)
        if not (0 <= x <= bed[0] and 0 <= y <= bed[1]):
            raise ProfileError(f"{where}: [{r.table}] ({x:g}, {y:g}) is off the bed")
        r.refuse_unread()
        wells.append(Well(color, x, y))
    return tuple(wells)


def _z_travel(
    tool: TableReader, where: str, lift: str, z_up: float, deepest: float
) -> float | None:
    """The optional ``[tool] z_travel`` (mm): must lie above the paper (z = 0) and every
    drawing depth, and below ``z_up``; only a Z lift has one."""
    z_travel = tool.get("z_travel", float, None)
    if z_travel is None:
        return None
    if lift != "z":
        raise ProfileError(f'{where}: [tool] z_travel needs lift = "z"')
    floor = max(0.0, deepest)
    if not floor < z_travel < z_up:
        raise ProfileError(
            f"{where}: [tool] z_travel ({z_travel:g}) must be above the paper and every "
            f"drawing depth ({floor:g}) and below z_up ({z_up:g})"
        )
    return z_travel


def _work_offset(machine: TableReader, homing: bool, room: tuple[float, float, float]):
    """``[machine] work_offset``: where work zero is in machine space (mm), default 0, 0, 0.
    A homing GRBL works in [-max_travel, 0]: the bed (``room``: width, height and the highest
    z used) must lie at or below machine zero."""
    v = (0.0, 0.0, 0.0)
    if "work_offset" in machine.data:
        v = machine.numbers("work_offset")
        if len(v) != 3:
            raise ProfileError(f"{machine.field_name('work_offset')} must be [x, y, z] in mm")
    if homing and any(o + r > 1e-9 for o, r in zip(v, room, strict=True)):
        need = ", ".join(f"{a} <= {-r:g}" for a, r in zip("xyz", room, strict=True))
        raise ProfileError(
            f"{machine.field_name('work_offset')} {list(v)} puts the bed above machine zero; a "
            f"homing GRBL works in [-max_travel, 0] ({need})"
        )
    return v


def _bed_and_canvas(bed: TableReader, canvas: TableReader, where: str) -> dict:
    """``[bed]`` and ``[canvas]``: the canvas (x, y, width, height, mm) must fit the bed and
    leave room to draw inside its margin."""
    bed_w = bed.get("width", float, positive=True)
    bed_h = bed.get("height", float, positive=True)
    cx = canvas.get("x", float, 0.0, minimum=0.0)
    cy = canvas.get("y", float, 0.0, minimum=0.0)
    cw = canvas.get("width", float, bed_w - cx, positive=True)
    ch = canvas.get("height", float, bed_h - cy, positive=True)
    if cx + cw > bed_w + 1e-9 or cy + ch > bed_h + 1e-9:
        raise ProfileError(
            f"{where}: [canvas] {cw:g}x{ch:g} mm at ({cx:g}, {cy:g}) does not fit the "
            f"{bed_w:g}x{bed_h:g} mm bed"
        )
    margin = canvas.get("margin", float, 0.0, minimum=0.0)
    if 2 * margin >= min(cw, ch):
        raise ProfileError(f"{where}: [canvas] margin {margin:g} mm leaves no room to draw")
    return {"bed_width": bed_w, "bed_height": bed_h, "canvas": (cx, cy, cw, ch), "margin": margin}


def _tool(tool: TableReader, where: str) -> dict:
    """``[tool]``: the kind of tool, how it lifts (Z heights or servo positions), its dwell and
    whether its strokes may be drawn backwards."""
    kind = tool.get("kind", str, choices=("pen", "brush"))
    lift = tool.get("lift", str, choices=("z", "servo"))
    if kind == "brush" and lift != "z":
        raise ProfileError(f'{where}: [tool] a brush needs lift = "z" (its width is a Z depth)')
    z_up = tool.get("z_up", float, 5.0)
    z_down = tool.get("z_down", float, 0.0)
    if lift == "z" and kind == "pen" and not z_up > z_down:
        raise ProfileError(f"{where}: [tool] z_up ({z_up:g}) must be above z_down ({z_down:g})")
    servo_up = tool.get("servo_up", int, 0, minimum=0) if lift == "servo" else 0
    servo_down = tool.get("servo_down", int, 0, minimum=0) if lift == "servo" else 0
    if lift == "servo":
        tool.get("servo_up", int)  # required for servos
        tool.get("servo_down", int)
        if servo_up == servo_down:
            raise ProfileError(f"{where}: [tool] servo_up and servo_down must differ")
    dwell = tool.get("dwell", float, 0.0, minimum=0.0)
    reversible = tool.get("reversible", bool, kind == "pen")
    if kind == "brush" and reversible:
        raise ProfileError(f"{where}: [tool] a brush is not reversible (strokes keep their start)")
    return {
        "kind": kind,
        "lift": lift,
        "z_up": z_up,
        "z_down": z_down,
        "servo_up": servo_up,
        "servo_down": servo_down,
        "dwell": dwell,
        "reversible": reversible,
    }


def _brush_depths(tool: TableReader, where: str, z_up: float, room: float):
    """``[tool] width_mm`` and ``depth_z``: the brush's mark width (mm) at each Z depth, widths
    rising and depths falling below the paper, the narrowest mark within ``room`` (mm)."""
    width_mm = tool.numbers("width_mm")
    depth_z = tool.numbers("depth_z")
    if len(width_mm) != len(depth_z):
        raise ProfileError(f"{where}: [tool] width_mm and depth_z must have the same length")
    if any(b <= a for a, b in zip(width_mm, width_mm[1:], strict=False)):
        raise ProfileError(f"{where}: [tool] width_mm must be strictly increasing")
    if max(depth_z) >= z_up:
        raise ProfileError(f"{where}: [tool] every depth_z must be below z_up ({z_up:g})")
    if min(width_mm) <= 0:
        raise ProfileError(f"{where}: [tool] every width_mm must be a positive number")
    if any(b >= a for a, b in zip(depth_z, depth_z[1:], strict=False)) or depth_z[0] >= 0:
        raise ProfileError(
            f"{where}: [tool] depth_z must fall below the paper (z < 0) and go deeper as "
            "width_mm grows"
        )
    if width_mm[0] > room:
        raise ProfileError(f"{where}: [tool] the narrowest brush mark does not fit the canvas")
    return width_mm, depth_z


def _feeds(feeds: TableReader, where: str) -> dict:
    """``[feeds]`` draw, travel and z (mm/min), each one G-code can write (three decimals)."""
    values = {key: feeds.get(key, float, positive=True) for key in ("draw", "travel", "z")}
    for key, value in values.items():
        if round(value, 3) == 0:
            # G-code writes feeds to three decimals: this one would be F0, which GRBL refuses
            raise ProfileError(
                f"{where}: [feeds] {key} must be at least 0.001 mm/min (written as F0, "
                f"which GRBL refuses with error:22), got {value!r}"
            )
    return {f"feed_{key}": value for key, value in values.items()}


def _brush_paint(tool: TableReader, plan: TableReader, where: str) -> dict:
    """A brush's ``[tool] opacity`` and ``fade`` (0..1) and its optional ``[plan.rinse]``."""
    opacity = tool.get("opacity", float, 1.0, positive=True)
    fade = tool.get("fade", float, 0.0, minimum=0.0)
    if opacity > 1 or fade > 1:
        raise ProfileError(f"{where}: [tool] opacity and fade must be between 0 and 1")
    rinse = None
    if "rinse" in plan.data:
        rr = plan.sub("rinse")
        rinse = (rr.get("x", float), rr.get("y", float), rr.get("z", float))
    return {"opacity": opacity, "fade": fade, "rinse": rinse}


# Fields read as they are: (field, table, key, type, default, checks), in reading order.
_PLAIN_TOP = (
    ("name", "", "name", str, ..., {}),
    ("description", "", "description", str, "", {}),
    ("transport", "", "transport", str, "serial", {"choices": TRANSPORTS}),
    ("baud", "", "baud", int, 115200, {"positive": True}),
    ("latency", "", "latency", float, 0.016, {"minimum": 0.0}),
    ("orientation", "canvas", "orientation", str, "auto", {"choices": ORIENTATIONS}),
    ("acceleration", "machine", "acceleration", float, ..., {"positive": True}),
    ("z_acceleration", "machine", "z_acceleration", float, ..., {"positive": True}),
    ("junction_deviation", "machine", "junction_deviation", float, 0.01, {"positive": True}),
    ("max_lines_per_second", "machine", "max_lines_per_second", float, 400.0, {"positive": True}),
    ("homing", "machine", "homing", bool, False, {}),
    ("tolerance", "plan", "tolerance", float, 0.05, {"minimum": 0.0}),
    ("min_segment", "plan", "min_segment", float, 0.2, {"minimum": 0.0}),
    ("join_distance", "plan", "join_distance", float, 0.0, {"minimum": 0.0}),
    ("reload_length", "plan", "reload_length", float, 0.0, {"minimum": 0.0}),
    ("dip_z", "plan", "dip_z", float, -5.0, {}),
    ("steps_per_mm", "machine", "steps_per_mm", float, 80.0, {"positive": True}),
)
_PLAIN_GRBL = (
    ("check_board", "machine", "check_board", bool, True, {}),
    ("homing_feed", "machine", "homing_feed", float, 25.0, {"positive": True}),
    ("homing_seek", "machine", "homing_seek", float, 500.0, {"positive": True}),
    ("homing_pulloff", "machine", "homing_pulloff", float, 1.0, {"minimum": 0.0}),
)


# Top-level entries read by their own parsers (lists of tables, the arm's reader).
_READ_ELSEWHERE = frozenset({"wells", "pens", "arm"})


def _plain(spec, tables: dict[str, TableReader]) -> dict:
    return {
        name: tables[table].get(key, kind, default, **checks)
        for name, table, key, kind, default, checks in spec
    }


def parse_profile(data: dict, where: str = "<profile>") -> Profile:
    """Validate a profile's TOML tables and build a :class:`Profile`."""
    top = TableReader(data, where)
    tables = {"": top}
    tables.update({k: top.sub(k) for k in ("bed", "canvas", "tool", "feeds", "machine", "plan")})
    tool = tables["tool"]
    fields = _bed_and_canvas(tables["bed"], tables["canvas"], where)
    fields.update(_tool(tool, where))
    kind, z_up = fields["kind"], fields["z_up"]
    _, _, cw, ch = fields["canvas"]
    room = min(cw, ch) - 2 * fields["margin"]
    if kind == "brush":
        width_mm, depth_z = _brush_depths(tool, where, z_up, room)
    else:
        width_mm, depth_z = (1.0,), (fields["z_down"],)
    z_travel = _z_travel(tool, where, fields["lift"], z_up, max(depth_z))
    fields.update(_feeds(tables["feeds"], where))
    wells = _wells(data, where, (fields["bed_width"], fields["bed_height"]))
    if kind == "brush" and not wells:
        raise ProfileError(f"{where}: a brush profile needs at least one [[wells]] entry")
    pens = _pens(data, tool, where, room) if kind == "pen" else ()
    paper_t = top.sub("paper", required=False)
    paper = _rgb(paper_t, "color", (255, 255, 255)) if paper_t else (255, 255, 255)
    fields["rinse"] = None
    if kind == "brush":
        fields.update(_brush_paint(tool, tables["plan"], where))
    dialect = top.get("dialect", str, "grbl", choices=DIALECTS)
    arm = None
    if dialect == "dobot":
        from devices.arm import parse_arm  # noqa: PLC0415  (numpy, for dobot profiles only)

        arm = parse_arm(data, where)
    fields.update(_plain(_PLAIN_TOP, tables))
    machine = tables["machine"]
    work_offset = _work_offset(
        machine,
        dialect == "grbl" and machine.get("homing", bool, False),
        (fields["bed_width"], fields["bed_height"], max(z_up, z_travel or z_up)),
    )
    fields.update(_plain(_PLAIN_GRBL, tables))
    for table in tables.values():
        table.refuse_unread(_READ_ELSEWHERE if table is top else frozenset())
    return Profile(
        dialect=dialect,
        width_mm=width_mm,
        depth_z=depth_z,
        wells=wells,
        source=where,
        pens=pens,
        z_travel=z_travel,
        paper=paper,
        arm=arm,
        work_offset=work_offset,
        **fields,
    )


def profile_names() -> list[str]:
    """Names of the profiles shipped with brushgraph, sorted."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def load_profile(name_or_path: str | Path) -> Profile:
    """Load a shipped profile by name (``pen-z``) or any profile file by path."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = PROFILE_DIR / f"{name_or_path}.toml"
        if not path.exists():
            raise ProfileError(
                f"unknown profile {name_or_path!r}; known: {', '.join(profile_names())}"
            )
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ProfileError(f"profile file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{path.name}: not valid TOML: {exc}") from None
    return parse_profile(data, path.name)


def all_profiles() -> list[Profile]:
    """Every shipped profile, by name."""
    return [load_profile(n) for n in profile_names()]
