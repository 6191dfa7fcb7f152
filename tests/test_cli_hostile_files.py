"""Hostile files on the command line, as a new user meets them: an SVG whose path data cannot
be drawn or read, an output name that would overwrite a photo with an export, a damaged image
given to ``new``. Each is one line naming the file, exit code 2, and nothing of the user's lost."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import pytest
import skimage.data

from brushgraph.cli import main
from tests.cli_support import one_line_error


@pytest.fixture(autouse=True)
def own_database(tmp_path, monkeypatch):
    """Commands that open the event log open one of this test's."""
    monkeypatch.setenv("BRUSHGRAPH_DB", f"sqlite:///{tmp_path / 'events.db'}")
    monkeypatch.setenv("BRUSHGRAPH_CACHE", str(tmp_path / "cache"))


def _svg(tmp_path: Path, body: str) -> Path:
    svg = tmp_path / "drawing.svg"
    svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100">{body}')
    return svg


@pytest.mark.parametrize(
    "body, said",
    [
        # a control point at 1e308: the curve's length overflows to infinity (was a traceback)
        ('<path d="M 10 10 C 1e308 1e308 5 5 90 90"/></svg>', "coordinates are out of range"),
        # cut short: the reader's reason, now with the file's name
        ('<path d="M 10 10 L 90', "not a readable SVG"),
    ],
)
def test_plot_names_an_svg_it_cannot_draw_in_one_line(capsys, tmp_path, body, said):
    svg = _svg(tmp_path, body)
    line = one_line_error(capsys, ["plot", str(svg), "--profile", "pen-z", "--dry-run"])
    assert line.startswith(f"brushgraph: error: {svg.name}: ") and said in line, line


def test_plot_still_draws_a_readable_svg(capsys, tmp_path):
    svg = _svg(tmp_path, '<path d="M 10 10 L 90 90"/></svg>')
    assert main(["plot", str(svg), "--profile", "pen-z", "--dry-run"]) == 0
    assert capsys.readouterr().out.startswith("1 strokes -> 1 paths")


@pytest.fixture()
def document(tmp_path, capsys) -> str:
    photo = tmp_path / "camera.png"
    iio.imwrite(photo, skimage.data.camera()[::8, ::8])
    assert main(["new", str(photo), "--max-side", "64"]) == 0
    out = capsys.readouterr().out
    return out.split('"doc_id": "')[1].split('"')[0]


@pytest.mark.parametrize(
    "argv, ending",
    [
        (["export", "{doc}", "-o", "{photo}"], "export file must end in .zip"),
        (["replay", "{doc}", "-o", "{photo}"], "SVG file must end in .svg"),
    ],
)
def test_an_output_named_like_a_photo_is_refused_and_the_photo_kept(
    capsys, tmp_path, document, argv, ending
):
    photo = tmp_path / "holiday.png"
    iio.imwrite(photo, skimage.data.coffee()[::16, ::16])
    before = photo.read_bytes()
    argv = [a.format(doc=document, photo=photo) for a in argv]
    assert one_line_error(capsys, argv) == f"brushgraph: error: {photo}: {ending}"
    assert photo.read_bytes() == before


def test_export_and_replay_still_write_their_own_kinds_of_file(capsys, tmp_path, document):
    assert main(["export", document, "-o", str(tmp_path / "doc.zip")]) == 0
    assert main(["replay", document, "-o", str(tmp_path / "doc.svg")]) == 0
    assert (tmp_path / "doc.zip").read_bytes()[:2] == b"PK"
    assert (tmp_path / "doc.svg").read_text().startswith("<svg")


def test_new_refuses_a_truncated_image_in_one_line_before_preparing(capsys, tmp_path):
    photo = tmp_path / "cut.png"
    iio.imwrite(photo, skimage.data.coffee())
    photo.write_bytes(photo.read_bytes()[:20000])
    line = one_line_error(capsys, ["new", str(photo)])  # one line: no "preparing …" before it
    assert line == f"brushgraph: error: {photo}: not a readable image (image file is truncated)"
    assert not (tmp_path / "events.db").exists()  # nothing was stored


def test_new_offers_only_the_formats_it_reads(capsys, tmp_path):
    with pytest.raises(SystemExit):
        main(["new", "--help"])
    offered = capsys.readouterr().out
    bmp = tmp_path / "camera.bmp"
    iio.imwrite(bmp, skimage.data.camera()[::8, ::8], extension=".bmp")
    line = one_line_error(capsys, ["new", str(bmp)])
    assert line == f"brushgraph: error: {bmp}: format BMP is not supported (PNG, JPEG, TIFF, WebP)"
    assert "BMP" not in offered and "(PNG, JPEG, TIFF, WebP)" in offered


def test_history_says_which_edit_each_undo_and_redo_took_back(capsys, tmp_path, document):
    events = tmp_path / "events.jsonl"
    lines = [
        '{"type": "threshold.set", "payload": {"lambda": 0.4}}',  # seq 2
        '{"type": "threshold.set", "payload": {"lambda": 0.6}}',  # seq 3
        '{"type": "undo", "payload": {}}',  # seq 4: takes back seq 3
        '{"type": "undo", "payload": {}}',  # seq 5: takes back seq 2
        '{"type": "redo", "payload": {}}',  # seq 6: brings back seq 2
        '{"type": "undo", "payload": {}}',  # seq 7: takes it back again
        '{"type": "undo", "payload": {}}',  # seq 8: nothing left to undo
    ]
    events.write_text("\n".join(lines) + "\n")
    assert main(["apply", document, str(events)]) == 0
    capsys.readouterr()
    assert main(["history", document]) == 0
    did = [ln.split("→ ", 1)[1] for ln in capsys.readouterr().out.splitlines()[3:]]
    assert did == [
        "undo of seq 3 (threshold.set)",
        "undo of seq 2 (threshold.set)",
        "redo of seq 2 (threshold.set)",
        "undo of seq 2 (threshold.set)",
        "changed nothing (nothing to undo)",
    ]


@pytest.mark.parametrize("kind", ["file", "directory"])
def test_plot_refuses_a_port_that_is_a_file_or_directory_before_planning(capsys, tmp_path, kind):
    strokes = tmp_path / "strokes.json"
    strokes.write_text(
        '{"format": "brushgraph-strokes", "version": 1, "width": 100, "height": 100, '
        '"background": [255, 255, 255], "strokes": [{"points": [[10, 10], [90, 90]], '
        '"widths": [2, 2], "color": [0, 0, 0], "layer": 0, "segment": 0}]}'
    )
    port = tmp_path / "ttyUSB0"
    port.write_bytes(b"") if kind == "file" else port.mkdir()
    argv = ["plot", str(strokes), "--profile", "pen-z", "--port", str(port)]
    line = one_line_error(capsys, argv)  # one line: no plan summary before it
    assert line.startswith(f"brushgraph: error: --port {port}: a {kind}, not a serial device")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["strokes.json", "ttyUSB0"]  # no job log


EMPTY_STROKES = (
    '{"format": "brushgraph-strokes", "version": 1, "width": 10, "height": 10, '
    '"background": [255, 255, 255], "strokes": []}'
)


@pytest.mark.parametrize(
    "name, text",
    [
        ("empty.svg", '<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100"></svg>'),
        (  # its one path's data unreadable (NaN): nothing left to draw
            "nan.svg",
            '<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100">'
            '<path d="M 10 10 L NaN 90"/></svg>',
        ),
        ("empty.json", EMPTY_STROKES),
    ],
)
def test_plot_refuses_an_input_with_nothing_to_draw(capsys, tmp_path, name, text):
    src = tmp_path / name
    src.write_text(text)
    gcode = tmp_path / "out.gcode"
    argv = ["plot", str(src), "--profile", "pen-z", "--dry-run", "-o", str(gcode)]
    line = one_line_error(capsys, argv, progress=True)
    assert line.startswith(f"brushgraph: error: {name}: nothing to draw on pen-z"), line
    assert not gcode.exists()
