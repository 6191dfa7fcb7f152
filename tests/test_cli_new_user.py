"""What a new user meets first on the command line: a mistake in a flag, a path or a file is one
line naming it, exit code 2, no traceback, and it is said before minutes of work, not after."""

from __future__ import annotations

import json
import math

import imageio.v3 as iio
import pytest
import skimage.data
from hypothesis import given, settings
from hypothesis import strategies as st

from brushgraph.cli import UserError, build_parser, main
from brushgraph.commands import plot as plot_command
from tests.cli_support import one_line_error


@pytest.fixture(scope="module")
def photo(tmp_path_factory):
    path = tmp_path_factory.mktemp("photo") / "camera.png"
    iio.imwrite(path, skimage.data.camera()[::4, ::4])
    return path


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["plot", "x.png", "--profile", "pen-z", "--max-length", "abc"], "--max-length"),
        (["plot", "x.png"], "--profile"),
        (["vectorize", "x.png", "-o", "o.svg", "--threshold", "1", "--detail", "1"], "--detail"),
        (["vectorize", "x.png", "-o", "x.svg", "--preset", "nosuch"], "nosuch"),
        (["serve", "--port", "70000"], "70000"),
        (["nosuch"], "nosuch"),
    ],
)
def test_a_bad_argument_is_one_line_naming_it_not_the_usage_block(capsys, argv, named):
    line = one_line_error(capsys, argv)
    assert named in line and "--help" in line and "usage:" not in line


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        (["--plot-minutes", "0"], "--plot-minutes"),
        (["--plot-minutes", "-5"], "--plot-minutes"),
        (["--plot-minutes", "nan"], "--plot-minutes"),
        (["--time-budget", "-1"], "--time-budget"),
        (["--scale", "0"], "--scale"),
        (["--max-side", "100000"], "--max-side"),
        (["--preview", "copy.txt"], "copy.txt"),
        (["--offset", "nan,nan"], "--offset"),  # was a traceback from the ordering's k-d tree
        (["--offset", "5"], "--offset"),
    ],
)
def test_plot_refuses_a_bad_option_before_drawing(capsys, photo, tmp_path, extra, named):
    extra = [str(tmp_path / a) if a.endswith(".txt") else a for a in extra]
    line = one_line_error(capsys, ["plot", str(photo), "--profile", "pen-z", "--dry-run", *extra])
    assert named in line
    # refused before the drawing: nothing on stderr says it started
    assert "drawing" not in line and list(tmp_path.iterdir()) == []


def test_plot_refuses_a_gcode_path_it_cannot_write_before_drawing(capsys, photo, tmp_path):
    missing = tmp_path / "no-such-dir" / "copy.gcode"
    line = one_line_error(capsys, ["plot", str(photo), "--profile", "pen-z", "-o", str(missing)])
    assert str(missing.parent) in line and "does not exist" in line
    line = one_line_error(capsys, ["plot", str(photo), "--profile", "pen-z", "-o", str(tmp_path)])
    assert str(tmp_path) in line and "directory" in line


def test_plot_to_a_serial_port_that_does_not_exist_says_so_before_planning(capsys, photo, tmp_path):
    port = tmp_path / "ttyUSB9"
    line = one_line_error(capsys, ["plot", str(photo), "--profile", "pen-z", "--port", str(port)])
    assert f"--port {port}: no such device" in line
    assert not list(tmp_path.iterdir())  # no job log was started


@settings(max_examples=60, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True))
def test_plot_minutes_are_accepted_exactly_when_positive_and_finite(minutes):
    args = build_parser().parse_args(
        ["plot", "x.png", "--profile", "pen-z", f"--plot-minutes={minutes!r}"]
    )
    good = 0 < minutes and math.isfinite(minutes)
    try:
        plot_command._check_plot_args(args)
        refused = None
    except UserError as exc:
        refused = str(exc)
    assert (refused is None) == good, refused
    if refused:
        assert refused.startswith("--plot-minutes must be a positive number")


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        (["--speed", "0"], "--speed"),  # was a division by zero in the pty thread
        (["--speed", "-1"], "--speed"),  # was a simulator that never answered
        (["--baud", "0"], "--baud"),
        (["--latency", "-1"], "--latency"),
        (["--drop-after", "0"], "--drop-after"),
        (["--png", "path.jpg"], "path.jpg"),
        (["--png", "no-such-dir/path.png"], "no-such-dir"),
        (["--link", "no-such-dir/grbl"], "no-such-dir"),
    ],
)
def test_simulate_refuses_a_bad_option_before_opening_a_pty(capsys, tmp_path, extra, named):
    extra = [str(tmp_path / a) if "/" in a or a.endswith(".jpg") else a for a in extra]
    line = one_line_error(capsys, ["simulate", "--profile", "pen-z", *extra])
    assert named in line
    assert not capsys.readouterr().out  # no pty path was printed


def test_paint_checks_threshold_and_output_before_reading_the_image(capsys, tmp_path):
    missing = str(tmp_path / "missing.png")
    out = str(tmp_path / "out.png")
    line = one_line_error(capsys, ["paint", missing, "-o", out, "--threshold", "0.3"])
    assert "--threshold only applies with --source regions" in line
    line = one_line_error(
        capsys, ["paint", missing, "-o", out, "--source", "regions", "--threshold", "2"]
    )
    assert "--threshold must be in [0, 1]" in line
    line = one_line_error(capsys, ["paint", missing, "-o", str(tmp_path)])
    assert "is a directory" in line


def test_new_names_the_file_once_when_it_is_missing_or_not_an_image(capsys, tmp_path):
    db = ["--db", f"sqlite:///{tmp_path / 'docs.db'}", "--cache-dir", str(tmp_path / "cache")]
    missing = tmp_path / "missing.png"
    assert one_line_error(capsys, ["new", str(missing), *db]).endswith(f"{missing}: no such file")
    line = one_line_error(capsys, ["new", str(tmp_path), *db])
    assert line.endswith(f"{tmp_path}: is a directory, not an image")
    text = tmp_path / "notes.png"
    text.write_text("not an image\n")
    capsys.readouterr()
    try:
        code = main(["new", str(text), *db])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    message = err.strip().splitlines()[-1]
    assert message == f"brushgraph: error: {text}: not an image file (unrecognised format)"


@pytest.mark.parametrize(
    "root",
    [
        'width="0" height="0"',  # was a ZeroDivisionError traceback
        'width="." height="10"',
        'height="10"',
        f'width="{"9" * 400}" height="1"',  # infinite as a float
    ],
)
def test_plot_refuses_an_svg_without_a_usable_size_in_one_line(capsys, tmp_path, root):
    svg = tmp_path / "drawing.svg"
    svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" {root}><path d="M0 0 L5 5"/></svg>')
    line = one_line_error(capsys, ["plot", str(svg), "--profile", "pen-z", "--dry-run"])
    assert line.endswith("drawing.svg: not an SVG with a width and height in px (from vectorize)")


@pytest.fixture
def document(tmp_path, monkeypatch, capsys):
    """A document made from skimage's camera (64 px) in a fresh database; its doc_id."""
    monkeypatch.setenv("BRUSHGRAPH_DB", f"sqlite:///{tmp_path / 'docs.db'}")
    monkeypatch.setenv("BRUSHGRAPH_CACHE", str(tmp_path / "cache"))
    image = tmp_path / "camera.png"
    iio.imwrite(image, skimage.data.camera()[::8, ::8])
    assert main(["new", str(image)]) == 0
    return json.loads(capsys.readouterr().out)["doc_id"]


def test_apply_stores_the_good_lines_and_names_a_line_that_is_not_utf8(capsys, tmp_path, document):
    events = tmp_path / "events.jsonl"
    good = json.dumps({"type": "threshold.set", "payload": {"lambda": 0.3}}).encode()
    events.write_bytes(good + b"\n\xff\xfe not text\n")  # was a UnicodeDecodeError traceback
    line = one_line_error(capsys, ["apply", document, str(events)], progress=True)
    assert "events.jsonl line 2: not UTF-8 text" in line and "head seq 2" in line
    assert main(["history", document, "--no-reports"]) == 0
    assert "λ = 0.3" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["history", "{doc}", "--limit", "0"], "--limit"),
        (["history", "{doc}", "--after", "-1"], "--after"),
        (["apply", "{doc}", "{tmp}/e.jsonl", "--snapshot-every", "0"], "--snapshot-every"),
        (["replay", "{doc}", "-o", "{tmp}/no-such-dir/r.svg"], "no-such-dir"),
        (["export", "{doc}", "-o", "{tmp}"], "is a directory"),
        (["import", "{tmp}/missing.zip"], "missing.zip: no such file"),
    ],
)
def test_event_log_commands_refuse_bad_options_and_paths_in_one_line(
    capsys, tmp_path, document, argv, named
):
    argv = [a.format(doc=document, tmp=tmp_path) for a in argv]
    assert named in one_line_error(capsys, argv)


def test_import_of_a_damaged_file_names_the_file(capsys, tmp_path, document):
    bundle = tmp_path / "doc.zip"
    assert main(["export", document, "-o", str(bundle)]) == 0
    damaged = tmp_path / "damaged.zip"
    damaged.write_bytes(bundle.read_bytes()[:1000])
    capsys.readouterr()
    line = one_line_error(capsys, ["import", str(damaged)])
    assert line.startswith(f"brushgraph: error: {damaged}: not a readable brushgraph-document")


def test_serve_refuses_a_working_size_every_upload_would_fail_on(capsys, tmp_path):
    db = f"sqlite:///{tmp_path / 'hub.db'}"
    line = one_line_error(capsys, ["serve", "--db", db, "--port", "0", "--max-side", "3"])
    assert line.endswith("--max-side must be in 16..8192, got 3")
    assert not (tmp_path / "hub.db").exists()  # refused before opening anything


def test_plot_finds_a_document_in_the_database_new_put_it_in(capsys, tmp_path, monkeypatch):
    """`brushgraph new photo` then `brushgraph plot DOC`, neither naming a database: the plot
    draws that document (it said 'give --db URL')."""
    monkeypatch.delenv("BRUSHGRAPH_DB", raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    monkeypatch.setenv("BRUSHGRAPH_CACHE", str(tmp_path / "cache"))
    image = tmp_path / "camera.png"
    iio.imwrite(image, skimage.data.camera()[::8, ::8])
    assert main(["new", str(image)]) == 0
    doc = json.loads(capsys.readouterr().out)["doc_id"]
    preview = tmp_path / "copy.png"
    assert main(["plot", doc, "--profile", "pen-z", "--dry-run", "--preview", str(preview)]) == 0
    out, err = capsys.readouterr()
    assert f"drawing document {doc}" in err and "estimated" in out
    assert iio.imread(preview).min() < 128  # something was drawn
    line = one_line_error(capsys, ["plot", "no-such-doc", "--profile", "pen-z", "--dry-run"], True)
    assert "no-such-doc: no such file, and no document of that id in sqlite:///" in line


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["vectorize", "{photo}", "-o", "{tmp}"], "is a directory"),
        (["vectorize", "{photo}", "-o", "{tmp}/drawing.png"], "must end in .svg"),
        (["vectorize", "{photo}", "-o", "{tmp}/no-such-dir/x.svg"], "does not exist"),
        (["inspect", "{photo}", "--ucm", "{tmp}/no-such-dir/u.png"], "does not exist"),
        (["inspect", "{photo}", "--ucm", "{tmp}/u.txt"], "must end in .png"),
        (["inspect", "{photo}", "--edges-map", "{tmp}"], "is a directory"),
    ],
)
def test_vectorize_and_inspect_refuse_an_output_they_cannot_write_before_working(
    capsys, photo, tmp_path, argv, named
):
    argv = [a.format(photo=photo, tmp=tmp_path) for a in argv]
    line = one_line_error(capsys, argv)
    assert named in line
    assert list(tmp_path.iterdir()) == []  # nothing written, and no work done to lose


def test_vectorize_summary_says_merged_only_when_it_merged(capsys, photo, tmp_path):
    out = tmp_path / "cut.svg"
    assert main(["vectorize", str(photo), "-o", str(out), "--threshold", "0.5", "-q"]) == 0
    line = capsys.readouterr().out
    assert "merged by fit" not in line and out.read_text().startswith("<")
    assert main(["vectorize", str(photo), "-o", str(out), "--preset", "poster", "--outline"]) == 0
    assert "(outlines only)" in capsys.readouterr().out


def test_a_port_that_cannot_be_opened_is_named_once_with_the_reason(tmp_path, monkeypatch):
    from devices.streamer import PortError, open_port

    monkeypatch.chdir(tmp_path)  # a bare name is looked up here, where no such device is
    with pytest.raises(PortError) as info:
        open_port("ttyNOPE", 115200)
    assert str(info.value) == "cannot open ttyNOPE: No such file or directory"


@pytest.mark.parametrize("command", ["paint", "vectorize", "plot"])
def test_a_one_pixel_image_is_refused_with_the_smallest_size_not_another_command(
    capsys, tmp_path, command
):
    dot = tmp_path / "dot.png"
    iio.imwrite(dot, skimage.data.camera()[:1, :1])
    extra = {"paint": ["-o", str(tmp_path / "p.png")], "vectorize": ["-o", str(tmp_path / "v.svg")]}
    argv = [command, str(dot), *extra.get(command, ["--profile", "pen-z", "--dry-run"])]
    line = one_line_error(capsys, argv, progress=True)
    assert "1x1 is too small" in line and "at least 2 pixels" in line and "vectorize" not in line
