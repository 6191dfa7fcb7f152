"""``brushgraph paint`` end to end on real files."""

from __future__ import annotations

import json

import numpy as np
import skimage.data
from PIL import Image

from brushgraph.cli import main
from engine.painting import StrokeList


def write_image(tmp_path, side: int = 96):
    img = skimage.data.chelsea()[::3, ::3][:side, :side]
    path = tmp_path / "in.png"
    Image.fromarray(img).save(path)
    return path, img


def test_paint_writes_png_json_svg_and_timelapse(tmp_path, capsys):
    src, img = write_image(tmp_path)
    out, js, svg, gif = (tmp_path / n for n in ("o.png", "s.json", "s.svg", "t.gif"))
    rc = main(["paint", str(src), "-o", str(out), "--strokes", str(js), "--svg", str(svg),
               "--timelapse", str(gif), "--levels", "12", "--grouping", "cones"])  # fmt: skip
    assert rc == 0
    captured = capsys.readouterr()
    assert "strokes" in captured.out and "%" in captured.err  # progress on stderr
    painted = np.asarray(Image.open(out))
    assert painted.shape == img.shape
    sl = StrokeList.from_json(json.loads(js.read_text()))
    assert (sl.width, sl.height) == (img.shape[1], img.shape[0]) and len(sl) > 0
    assert svg.read_text().startswith("<svg") and svg.read_text().count("<path") == len(sl)
    assert Image.open(gif).n_frames > 1
    # Same input, same settings: the same stroke list.
    js2 = tmp_path / "s2.json"
    main(["paint", str(src), "-o", str(out), "--strokes", str(js2), "--levels", "12",
          "--grouping", "cones", "-q"])  # fmt: skip
    assert js2.read_text() == js.read_text()


def test_paint_config_file_and_flags(tmp_path):
    src, _ = write_image(tmp_path, 64)
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({"levels": 6, "alpha": 0.5}))
    js = tmp_path / "s.json"
    assert main(["paint", str(src), "-o", str(tmp_path / "o.png"), "--strokes", str(js),
                 "--config", str(cfg), "--levels", "8", "-q"]) == 0  # fmt: skip
    few = len(json.loads(js.read_text())["strokes"])
    assert main(["paint", str(src), "-o", str(tmp_path / "o.png"), "--strokes", str(js),
                 "--levels", "40", "-q"]) == 0  # fmt: skip
    assert len(json.loads(js.read_text())["strokes"]) > few


def test_paint_regions_source_uses_the_contour_graph(tmp_path):
    src, _ = write_image(tmp_path, 64)
    js = tmp_path / "s.json"
    rc = main(["paint", str(src), "-o", str(tmp_path / "o.png"), "--strokes", str(js),
               "--source", "regions", "--threshold", "0.3", "-q"])  # fmt: skip
    assert rc == 0
    assert len(StrokeList.from_json(json.loads(js.read_text()))) > 0


def test_paint_errors_are_one_line_and_exit_2(tmp_path, capsys):
    src, _ = write_image(tmp_path, 32)
    cases = [
        (["paint", str(tmp_path / "missing.png"), "-o", str(tmp_path / "o.png")], "no such file"),
        (["paint", str(src), "-o", str(tmp_path / "o.jpg")], ".png"),
        (["paint", str(src), "-o", str(tmp_path / "o.png"), "--levels", "1"], "levels"),
        (["paint", str(src), "-o", str(tmp_path / "nodir" / "o.png")], "does not exist"),
        (["paint", str(src), "-o", str(tmp_path / "o.png"), "--threshold", "0.2"], "regions"),
    ]
    bad_cfg = tmp_path / "bad.json"
    bad_cfg.write_text('{"levles": 3}')
    cases.append((["paint", str(src), "-o", str(tmp_path / "o.png"), "--config", str(bad_cfg)],
                  "levles"))  # fmt: skip
    not_image = tmp_path / "x.png"
    not_image.write_bytes(b"not an image")
    cases.append((["paint", str(not_image), "-o", str(tmp_path / "o.png")], "x.png"))
    for argv, needle in cases:
        assert main([*argv, "-q"]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], (argv, err)
