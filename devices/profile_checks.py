"""The readers of a machine profile's parts that check more than one field's type: colours,
bed and canvas, tool, brush depths, feeds, paint, pens, wells, Z travel and work offset.

Each reads its fields through a :class:`TableReader` and raises :class:`ProfileError` with one
line naming the file, the table and what is wrong; :func:`devices.profiles.parse_profile`
calls them in reading order.
"""

from __future__ import annotations

from devices.profile_model import Pen, Well
from devices.profile_tables import ProfileError, TableReader


def read_rgb(r: TableReader, key: str, default=None) -> tuple[int, int, int]:
    """The colour at ``key``: three integers 0-255 (``default`` where the key is absent and a
    default is given)."""
    r.read.add(key)
    if key not in r.data and default is not None:
        return default
    colour = r.numbers(key)
    if len(colour) != 3 or any(not 0 <= c <= 255 or c != int(c) for c in colour):
        raise ProfileError(f"{r.field_name(key)} must be three integers 0-255")
    return tuple(int(c) for c in colour)


def _tables(entries: list, where: str, name: str):
    """A TableReader for each entry of a ``[[name]]`` array of tables."""
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise ProfileError(f"{where}: {name} #{i + 1} must be a table")
        yield TableReader(entry, where, f"{name} #{i + 1}")


def read_pens(data: dict, tool: TableReader, where: str, room: float) -> tuple[Pen, ...]:
    """The pens: ``[[pens]]`` entries, or the one pen of ``[tool] pen_width`` and
    ``pen_color``; each must fit the drawable room (mm, the canvas minus its margins)."""
    width = tool.get("pen_width", float, 0.5, positive=True)
    pens = [Pen(read_rgb(tool, "pen_color", (0, 0, 0)), width)]
    raw = data.get("pens")
    if raw is not None:
        if not isinstance(raw, list) or not raw:
            raise ProfileError(f"{where}: pens must be a list of [[pens]] tables")
        pens = [
            Pen(read_rgb(r, "color"), r.get("width", float, positive=True))
            for r in _tables(raw, where, "pens")
        ]
    for i, pen in enumerate(pens):
        if pen.width > room:
            raise ProfileError(
                f"{where}: pen {i + 1} ({pen.width:g} mm) is wider than the canvas room "
                f"({room:g} mm)"
            )
    return tuple(pens)


def read_wells(data: dict, where: str, bed: tuple[float, float]) -> tuple[Well, ...]:
    """The ``[[wells]]`` entries; each must stand on the bed (``bed``: width, height in mm)."""
    raw = data.get("wells", []) or []
    if not isinstance(raw, list):
        raise ProfileError(f"{where}: wells must be a list of [[wells]] tables")
    wells = []
    for r in _tables(raw, where, "wells"):
        colour = read_rgb(r, "color")
        x, y = r.get("x", float), r.get("y", float)
        if not (0 <= x <= bed[0] and 0 <= y <= bed[1]):
            raise ProfileError(f"{where}: [{r.table}] ({x:g}, {y:g}) is off the bed")
        r.refuse_unread()
        wells.append(Well(colour, x, y))
    return tuple(wells)


def read_z_travel(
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


def read_work_offset(machine: TableReader, homing: bool, room: tuple[float, float, float]):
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


def read_bed_and_canvas(bed: TableReader, canvas: TableReader, where: str) -> dict:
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


def read_tool(tool: TableReader, where: str) -> dict:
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


def read_brush_depths(tool: TableReader, where: str, z_up: float, room: float):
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


def read_feeds(feeds: TableReader, where: str) -> dict:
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


def read_brush_paint(tool: TableReader, plan: TableReader, where: str) -> dict:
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
