"""Hostile input on the command line: a decompression bomb, options given out of range, outputs
the system will not let us write, a simulator left idle. Each mistake is one line on stderr
naming what is wrong in the user's terms (the option typed, the file given, the image's size and
the limit), with exit code 2, no blank line before it, and nothing of the user's lost."""

from __future__ import annotations

import io
import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import pytest
import skimage.data
from PIL import Image

from brushgraph.commands.plot_simulate import simulated_time_spent
from engine.errors import InputError
from engine.image import DEFAULT_MAX_PIXELS, declared_size, load_image_bytes
from simulators.toolpath import Segment
from tests.cli_support import one_line_error
from tests.conftest import png_header

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def photo(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("photo") / "camera.png"
    iio.imwrite(path, skimage.data.camera()[::8, ::8])
    return path


@pytest.fixture(autouse=True)
def own_database(tmp_path, monkeypatch):
    """Commands that open the event log open one of this test's."""
    monkeypatch.setenv("BRUSHGRAPH_DB", f"sqlite:///{tmp_path / 'events.db'}")
    monkeypatch.setenv("BRUSHGRAPH_CACHE", str(tmp_path / "cache"))


def error_line(capsys, argv: list[str]) -> str:
    """Run ``brushgraph argv``: its one error line, after any progress lines."""
    return one_line_error(capsys, argv, progress=True)


def simulate_error_line(argv: list[str]) -> str:
    """Run ``brushgraph simulate argv`` in its own process (an option it wrongly accepts starts
    a simulator that runs until stopped: the timeout fails the test instead of hanging it);
    assert what :func:`error_line` does; return the line."""
    out = subprocess.run(
        [sys.executable, "-m", "brushgraph", "simulate", "--profile", "pen-z", *argv],
        capture_output=True,
        text=True,
        timeout=60,
    )
    lines = out.stderr.splitlines()
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and "" not in lines and len(lines) == 1, out.stderr
    assert out.stdout == ""  # no pty path printed
    return lines[0]


# ---- a decompression bomb says its size and the limit ------------------------------------


@pytest.mark.parametrize(
    "command",
    [
        ["vectorize", "{img}", "-o", "{tmp}/o.svg"],  # with its progress line open
        ["paint", "{img}", "-o", "{tmp}/o.png", "-q"],
        ["plot", "{img}", "--profile", "pen-z", "--dry-run"],
    ],
)
def test_a_decompression_bomb_is_refused_naming_its_size_and_the_limit(capsys, tmp_path, command):
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(png_header(50_000, 50_000))
    argv = [a.format(img=bomb, tmp=tmp_path) for a in command]
    line = error_line(capsys, argv)
    assert line == (
        f"brushgraph: error: {bomb}: 50000x50000 is 2,500,000,000 pixels, "
        f"above the limit of {DEFAULT_MAX_PIXELS:,}"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bomb.png"]  # nothing written


def test_the_limit_named_is_the_one_that_refused():
    # past Pillow's own hard limit (twice its MAX_IMAGE_PIXELS) the header is read to say the
    # size; a limit above Pillow's is not claimed
    pillow = 2 * Image.MAX_IMAGE_PIXELS
    with pytest.raises(InputError) as exc:
        load_image_bytes(png_header(50_000, 50_000), max_pixels=10 * pillow, name="big.png")
    assert (
        str(exc.value)
        == f"big.png: 50000x50000 is 2,500,000,000 pixels, above the limit of {pillow:,}"
    )


def test_an_image_under_the_limit_is_not_refused_as_a_bomb():
    # 95 Mpx: over Pillow's warning threshold (89 Mpx), under ours (100 Mpx): decoded, and
    # refused here only because the file holds no pixels
    with pytest.raises(InputError) as exc:
        load_image_bytes(png_header(10_000, 9_500), name="tall.png")
    assert "not a readable image" in str(exc.value) and "limit" not in str(exc.value)


def test_declared_size_reads_any_format_header_without_decoding():
    gif = io.BytesIO()
    Image.new("RGB", (3, 2)).save(gif, "GIF")
    data = bytearray(gif.getvalue())
    data[6:10] = struct.pack("<HH", 60_000, 50_000)  # the logical screen size
    assert declared_size(bytes(data)) == (60_000, 50_000)
    assert declared_size(png_header(50_000, 40_000)) == (50_000, 40_000)
    assert declared_size(b"not an image") is None


# ---- an option out of range is named as the user typed it ---------------------------------


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["vectorize", "{img}", "-o", "{tmp}/o.svg", "--min-region", "-5"], "--min-region"),
        (["inspect", "{img}", "--min-region", "100001"], "--min-region"),
        (["new", "{img}", "--max-side", "5"], "--max-side"),
        (["paint", "{img}", "-o", "{tmp}/o.png", "--levels", "-5"], "--levels"),
        (["paint", "{img}", "-o", "{tmp}/o.png", "--levels", "1"], "--levels"),
        (["paint", "{img}", "-o", "{tmp}/o.png", "--seed", "-5"], "--seed"),
        (["history", "DOC", "--limit", "99999999999999999999"], "--limit"),  # was OverflowError
        (["history", "DOC", "--after", "-1"], "--after"),
        (["replay", "DOC", "--to", "0", "-o", "{tmp}/o.svg"], "--to"),
        (["apply", "DOC", "{tmp}/e.jsonl", "--snapshot-every", "0"], "--snapshot-every"),
        (["simulate", "--speed", "20000"], "--speed"),
        (["simulate", "--latency", "1e99"], "--latency"),
        (["simulate", "--latency", "nan"], "--latency"),
    ],
)
def test_an_option_out_of_range_is_named_as_typed(capsys, photo, tmp_path, argv, named):
    argv = [a.format(img=photo, tmp=tmp_path) for a in argv]
    if argv[0] == "simulate":
        line = simulate_error_line(argv[1:])
    else:
        line = error_line(capsys, argv)
    assert f"error: {named} must be" in line, line
    assert "_" not in line.split(" must be")[0]  # not min_region, max_side, snapshot_every
    assert list(tmp_path.iterdir()) == [] or argv[0] in ("history", "replay", "apply")


@pytest.mark.parametrize(
    ("settings", "said"),
    [
        ('{"levels": "x"}', "levels must be an integer, got 'x'"),
        ('{"levelz": 3}', "unknown field 'levelz'"),
    ],
)
def test_a_bad_paint_config_file_is_named_with_the_setting(capsys, photo, tmp_path, settings, said):
    config = tmp_path / "settings.json"
    config.write_text(settings)
    line = error_line(
        capsys, ["paint", str(photo), "-o", str(tmp_path / "o.png"), "--config", str(config)]
    )
    assert line == f"brushgraph: error: {config}: {said}"


def test_plot_refuses_a_stroke_list_with_absurd_coordinates_in_one_line(capsys, tmp_path):
    strokes = {
        "format": "brushgraph-strokes",
        "version": 1,
        "width": 64,
        "height": 48,
        "strokes": [
            {"points": [[10, 10], [20, 20]], "widths": [2, 2], "color": [0, 0, 0]},
            {"points": [[10, 10], [1e308, -1e308]], "widths": [2, 2], "color": [0, 0, 0]},
        ],
    }
    path = tmp_path / "big.json"
    path.write_text(json.dumps(strokes))
    # the only line: refused on reading, before "planning …" and numpy's overflow warning
    line = one_line_error(capsys, ["plot", str(path), "--profile", "pen-z", "--dry-run"])
    assert "strokes[1].points" in line and "big.json" in line, line


# ---- outputs the system will not write are refused before any work, losing nothing --------


@pytest.mark.parametrize(
    ("command", "what"),
    [
        (["vectorize", "{img}", "-o", "/proc/o.svg"], "SVG"),
        (["inspect", "{img}", "--ucm", "/proc/u.png"], "contour map"),  # was after the work
        (["paint", "{img}", "-o", "{tmp}/o.png", "--strokes", "/proc/s.json"], "stroke list"),
        (["plot", "{img}", "--profile", "pen-z", "--dry-run", "-o", "/proc/x.gcode"], "G-code"),
        (["simulate", "--png", "/proc/x.png"], "tool-path PNG"),  # was after the run
    ],
)
def test_an_unwritable_output_is_refused_before_the_work(capsys, photo, tmp_path, command, what):
    kept = tmp_path / "o.png"
    kept.write_bytes(b"the user's earlier painting")
    argv = [a.format(img=photo, tmp=tmp_path) for a in command]
    if argv[0] == "simulate":
        line = simulate_error_line(argv[1:])
    else:
        line = error_line(capsys, argv)
    assert line.startswith("brushgraph: error: /proc/") and f"cannot write the {what} file" in line
    assert "…" not in capsys.readouterr().err  # no stage started
    assert kept.read_bytes() == b"the user's earlier painting"  # the other output untouched


def test_the_output_probe_changes_no_file_that_is_there(capsys, photo, tmp_path):
    out = tmp_path / "o.svg"
    out.write_text("an earlier drawing")
    line = error_line(capsys, ["vectorize", str(photo), "-o", str(out), "--min-region", "-1"])
    assert "--min-region" in line
    assert out.read_text() == "an earlier drawing"


def test_simulate_refuses_to_replace_a_file_with_its_link(tmp_path):
    precious = tmp_path / "notes.txt"
    precious.write_text("not a pty")
    line = simulate_error_line(["--link", str(precious)])
    assert f"--link {precious}: a file is there" in line
    assert precious.read_text() == "not a pty" and not precious.is_symlink()


# ---- simulate says how its simulated time was spent --------------------------------------


def _segment(t0: float, t1: float, touch: bool = True) -> Segment:
    return Segment((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), t0, t1, touch, 1)


def test_simulated_time_waiting_for_a_host_is_reported_as_idle_not_as_the_plot():
    # at --speed 200 a minute of waiting is 12,000 simulated seconds; the plot took 11
    segments = [_segment(10.0, 12.0), _segment(12.0, 15.0, False), _segment(20.0, 21.0)]
    assert simulated_time_spent(segments, 12_000.0) == (
        "11.0 s from the first move to the last (6.0 s moving), "
        "idle the other 11989.0 s of 12000.0 s simulated"
    )
    assert simulated_time_spent([], 300.0) == "idle all 300.0 s simulated"


# ---- make run takes a port -----------------------------------------------------------------


@pytest.mark.parametrize(("extra", "tail"), [(["PORT=8123"], " --port 8123"), ([], "")])
def test_make_run_passes_the_port_it_is_given(extra, tail):
    # run from `make test` too: the parent make's flags would add "Entering directory" lines
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MAKELEVEL", "MFLAGS")}
    out = subprocess.run(
        ["make", "--no-print-directory", "-n", "run", *extra],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
        env=env,
    )
    assert out.stdout.splitlines()[-1].rstrip() == f".venv/bin/brushgraph run-default{tail}"


# ---- nothing overwrites the input; a drawing off the bed is refused before drawing -------


@pytest.mark.parametrize(
    ("command", "flag"),
    [
        (["paint", "{img}", "-o", "{img}", "-q"], "-o"),
        (["inspect", "{img}", "--ucm", "{img}"], "--ucm"),
        (["plot", "{img}", "--profile", "pen-z", "--dry-run", "--preview", "{img}"], "--preview"),
    ],
)
def test_an_output_that_is_the_input_is_refused_and_the_photo_kept(capsys, tmp_path, command, flag):
    img = tmp_path / "photo.png"
    iio.imwrite(img, skimage.data.camera()[::8, ::8])
    before = img.read_bytes()
    line = error_line(capsys, [a.format(img=img) for a in command])
    assert (
        line == f"brushgraph: error: {flag} {img} is the input file; give the output another name"
    )
    assert img.read_bytes() == before


@pytest.mark.parametrize(
    ("placement", "said"),
    [
        (["--scale", "100"], "--scale 100 makes the drawing 6400 x 6400 mm at (-3050, -3100) mm"),
        (
            ["--scale", "1e99"],
            "--scale 1e+99 makes the drawing 6.4e+100 x 6.4e+100 mm",
        ),  # traceback
        (
            ["--scale", "1", "--offset", "250,0"],
            "--scale 1 makes the drawing 64 x 64 mm at (250, 0)",
        ),
    ],
)
def test_plot_refuses_a_scale_that_puts_an_image_off_the_bed_before_drawing(
    capsys, photo, placement, said
):
    # the 64 x 64 px photo; pen-z's bed is 300 x 200 mm (--scale 100 hatched for minutes)
    line = error_line(capsys, ["plot", str(photo), "--profile", "pen-z", "--dry-run", *placement])
    assert said in line and line.endswith("off the 300 x 200 mm bed of pen-z"), line


def test_an_error_naming_a_file_with_a_newline_stays_on_one_line(capsys, tmp_path):
    odd = tmp_path / "two\nlines.png"
    line = error_line(capsys, ["vectorize", str(odd), "-o", str(tmp_path / "o.svg"), "-q"])
    assert line == f"brushgraph: error: {tmp_path}/two lines.png: no such file"
