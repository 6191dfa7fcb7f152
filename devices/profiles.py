"""Machine profiles: TOML files describing a plotter (bed, canvas, tool, feeds, wells).

Profiles ship in ``devices/profiles/*.toml``; a user may also pass a path to their own file.
Every field is checked on load, and a bad one raises :class:`ProfileError` naming the file and
the field (``pen-z.toml: [feeds] draw must be a positive number, got -3``).

This module loads and parses; the value it builds is :mod:`devices.profile_model`'s, the checks
that span several fields are :mod:`devices.profile_checks`' and the typed reading of one table
is :mod:`devices.profile_tables`'. The names below are the public API, as before the split.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from devices.profile_checks import (
    read_bed_and_canvas,
    read_brush_depths,
    read_brush_paint,
    read_feeds,
    read_pens,
    read_rgb,
    read_tool,
    read_wells,
    read_work_offset,
    read_z_travel,
)
from devices.profile_model import DIALECTS, ORIENTATIONS, TRANSPORTS, Pen, Profile, Well
from devices.profile_tables import ProfileError, TableReader

__all__ = [
    "DIALECTS",
    "ORIENTATIONS",
    "PROFILE_DIR",
    "TRANSPORTS",
    "Pen",
    "Profile",
    "ProfileError",
    "Well",
    "all_profiles",
    "load_profile",
    "parse_profile",
    "profile_names",
]

PROFILE_DIR = Path(__file__).parent / "profiles"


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
    fields = read_bed_and_canvas(tables["bed"], tables["canvas"], where)
    fields.update(read_tool(tool, where))
    kind, z_up = fields["kind"], fields["z_up"]
    _, _, cw, ch = fields["canvas"]
    room = min(cw, ch) - 2 * fields["margin"]
    if kind == "brush":
        width_mm, depth_z = read_brush_depths(tool, where, z_up, room)
    else:
        width_mm, depth_z = (1.0,), (fields["z_down"],)
    z_travel = read_z_travel(tool, where, fields["lift"], z_up, max(depth_z))
    fields.update(read_feeds(tables["feeds"], where))
    wells = read_wells(data, where, (fields["bed_width"], fields["bed_height"]))
    if kind == "brush" and not wells:
        raise ProfileError(f"{where}: a brush profile needs at least one [[wells]] entry")
    pens = read_pens(data, tool, where, room) if kind == "pen" else ()
    paper_t = top.sub("paper", required=False)
    paper = read_rgb(paper_t, "color", (255, 255, 255)) if paper_t else (255, 255, 255)
    fields["rinse"] = None
    if kind == "brush":
        fields.update(read_brush_paint(tool, tables["plan"], where))
    dialect = top.get("dialect", str, "grbl", choices=DIALECTS)
    arm = None
    if dialect == "dobot":
        from devices.arm import parse_arm  # numpy, for dobot profiles only

        arm = parse_arm(data, where)
    fields.update(_plain(_PLAIN_TOP, tables))
    machine = tables["machine"]
    work_offset = read_work_offset(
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
