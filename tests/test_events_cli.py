"""The event-log CLI end to end on a real database: new, apply (stopping at a bad line), docs,
history, replay to SVG, verify (and its failure), export and import reproducing the hashes."""

import io
import json
import sqlite3
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from PIL import Image

from brushgraph.cli import main


def _image_bytes() -> bytes:
    """48×64: two flat rectangles on a light ground (fast to prepare)."""
    img = np.full((48, 64, 3), 210, np.uint8)
    img[6:26, 6:30] = (170, 50, 40)
    img[20:42, 34:58] = (40, 60, 170)
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, "PNG")
    return buf.getvalue()


IMAGE = _image_bytes()


@pytest.fixture
def env(tmp_path, monkeypatch):
    monkeypatch.setenv("BRUSHGRAPH_DB", f"sqlite:///{tmp_path / 'cli.db'}")
    monkeypatch.setenv("BRUSHGRAPH_CACHE", str(tmp_path / "cache"))
    (tmp_path / "in.png").write_bytes(IMAGE)
    return tmp_path


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def new_doc(capsys, env, title="walk"):
    code, out, _ = run(capsys, "new", env / "in.png", "--title", title)
    assert code == 0
    return json.loads(out)


def write_jsonl(path, lines):
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def test_new_apply_history_replay_verify(capsys, env):
    doc = new_doc(capsys, env)
    assert set(doc) >= {"doc_id", "edit_token", "view_token", "state_hash"}
    d = doc["doc_id"]
    write_jsonl(
        env / "ev.jsonl",
        [
            '{"type": "threshold.set", "payload": {"lambda": 0.4}}',
            '{"type": "plot.started", "payload": {"job_id": "j1", "profile": "a4"}}',
            "",
            '{"type": "undo", "payload": {}, "author": "bob"}',
            '{"type": "threshold.set", "payload": {"lambda": "high"}}',
            '{"type": "redo", "payload": {}}',
        ],
    )
    code, _, err = run(capsys, "apply", d, env / "ev.jsonl", "--author", "ann")
    assert code == 2
    assert "line 5" in err and "payload.lambda" in err and "3 new events" in err
    code, out, _ = run(capsys, "history", d)
    lines = out.splitlines()
    assert [ln.split()[0] for ln in lines] == ["1", "2", "3", "4"]
    assert "ann" in lines[1] and "threshold.set" in lines[1] and "0.4" in lines[1]
    assert "bob" in lines[3] and "undo" in lines[3]

    # Fix the line and apply the same file again: the first lines are not stored twice.
    text = (env / "ev.jsonl").read_text().replace('"high"', "0.9")
    (env / "ev.jsonl").write_text(text)
    code, out, _ = run(capsys, "apply", d, env / "ev.jsonl", "--author", "ann")
    assert code == 0
    summary = json.loads(out)
    assert (summary["stored"], summary["duplicates"], summary["head_seq"]) == (2, 3, 6)

    code, out, _ = run(capsys, "history", d, "--json", "--after", "4")
    stored = [json.loads(x) for x in out.splitlines()]
    assert [e["seq"] for e in stored] == [5, 6] and stored[0]["payload"] == {"lambda": 0.9}
    assert stored[-1]["state_hash"] == summary["state_hash"]

    code, out, _ = run(capsys, "replay", d, "--to", 2, "-o", env / "at2.svg")
    assert code == 0 and json.loads(out)["seq"] == 2
    root = ET.parse(env / "at2.svg").getroot()
    assert root.tag.endswith("svg")
    assert (
        json.loads(out)["state_hash"]
        == json.loads(run(capsys, "history", d, "--json", "--after", 1, "--limit", 1)[1])[
            "state_hash"
        ]
    )

    code, out, _ = run(capsys, "docs")
    assert d in out and "walk" in out
    code, out, _ = run(capsys, "verify", d)
    assert code == 0 and out.startswith(f"ok {d}: 6 events")

    raw = sqlite3.connect(env / "cli.db")
    raw.execute("UPDATE events SET payload = '{\"lambda\":0.5}' WHERE seq = 2")
    raw.commit()
    raw.close()
    code, _, err = run(capsys, "verify", d)
    assert code == 1 and "CHAIN MISMATCH" in err and "seq 2" in err


def test_export_import_reproduces_the_hashes(capsys, env, monkeypatch):
    d = new_doc(capsys, env)["doc_id"]
    write_jsonl(
        env / "ev.jsonl",
        [json.dumps({"type": "threshold.set", "payload": {"lambda": i / 20}}) for i in range(12)],
    )
    assert run(capsys, "apply", d, env / "ev.jsonl")[0] == 0
    _, before, _ = run(capsys, "history", d, "--json")
    assert run(capsys, "export", d, "-o", env / "doc.zip")[0] == 0
    # The same document exports to the same bytes.
    assert run(capsys, "export", d, "-o", env / "again.zip")[0] == 0
    assert (env / "doc.zip").read_bytes() == (env / "again.zip").read_bytes()
    code, _, err = run(capsys, "import", env / "doc.zip")
    assert code == 2 and "already exists" in err

    monkeypatch.setenv("BRUSHGRAPH_DB", f"sqlite:///{env / 'other.db'}")
    code, out, _ = run(capsys, "import", env / "doc.zip")
    assert code == 0
    imported = json.loads(out)
    assert imported["doc_id"] == d and imported["head_seq"] == 13
    _, after, _ = run(capsys, "history", d, "--json")
    assert after == before
    code, out, _ = run(capsys, "verify")
    assert code == 0 and "13 events" in out


def test_import_refuses_a_doctored_file(capsys, env, monkeypatch):
    import zipfile

    d = new_doc(capsys, env)["doc_id"]
    write_jsonl(env / "ev.jsonl", ['{"type": "threshold.set", "payload": {"lambda": 0.3}}'])
    run(capsys, "apply", d, env / "ev.jsonl")
    run(capsys, "export", d, "-o", env / "doc.zip")
    src = zipfile.ZipFile(env / "doc.zip")

    def doctored(path, drop_chain: bool) -> None:
        out = io.BytesIO()
        with zipfile.ZipFile(out, "w") as z:
            for name in src.namelist():
                data = src.read(name)
                if name == "events.jsonl":
                    data = data.replace(b'"lambda":0.3', b'"lambda":0.8')
                    if drop_chain:  # as a file written before the chain: the replay catches it
                        lines = [json.loads(x) for x in data.decode().splitlines()]
                        data = "".join(
                            json.dumps({k: v for k, v in e.items() if k != "chain_hash"}) + "\n"
                            for e in lines
                        ).encode()
                z.writestr(name, data)
        path.write_bytes(out.getvalue())

    doctored(env / "bad.zip", drop_chain=False)
    doctored(env / "bad_unchained.zip", drop_chain=True)
    monkeypatch.setenv("BRUSHGRAPH_DB", f"sqlite:///{env / 'other.db'}")
    code, _, err = run(capsys, "import", env / "bad.zip")
    assert code == 2 and "events.jsonl line 2: chain hash" in err and "altered" in err
    code, _, err = run(capsys, "import", env / "bad_unchained.zip")
    assert code == 2 and "HASH MISMATCH" in err and "seq 2" in err
    code, out, _ = run(capsys, "docs", "--json")
    assert out == ""  # nothing was stored
    (env / "junk.zip").write_bytes(b"not a zip")
    code, _, err = run(capsys, "import", env / "junk.zip")
    assert code == 2 and "not a readable" in err


def test_user_errors_are_one_line(capsys, env):
    (env / "bad.png").write_bytes(b"not an image")
    code, _, err = run(capsys, "new", env / "bad.png")
    assert code == 2 and err.strip().splitlines()[-1].startswith("brushgraph: error:")
    assert not (env / "cli.db").exists()  # a refused image stores nothing
    new_doc(capsys, env)
    code, _, err = run(capsys, "history", "no-such-doc")
    assert code == 2 and "no document" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "argv",
    [
        ["docs"],
        ["history", "DOC"],
        ["replay", "DOC", "-o", "{tmp}/r.svg"],
        ["verify", "DOC"],
        ["export", "DOC", "-o", "{tmp}/d.zip"],
    ],
)
def test_commands_that_only_read_do_not_create_a_database(capsys, tmp_path, argv):
    db = tmp_path / "missing" / "x.db"
    argv = [a.format(tmp=tmp_path) for a in argv] + ["--db", f"sqlite:///{db}"]
    code, _, err = run(capsys, *argv)
    line = _one_line_error(code, err, f"no database at {db}", "brushgraph new")
    assert len(err.strip().splitlines()) == 1, err
    assert "created" not in line
    assert list(tmp_path.iterdir()) == []  # no directory, no database, no output


def _one_line_error(code, err, *needles):
    """Exit 2 and one error line holding ``needles``: the last line of stderr, progress lines
    (which start with two spaces or "preparing") before it, nothing else."""
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert code == 2 and "Traceback" not in err, err
    assert lines[-1].startswith("brushgraph: error: "), err
    assert all(ln.startswith(("  ", "preparing ")) for ln in lines[:-1]), err
    for needle in needles:
        assert needle in lines[-1], lines[-1]
    return lines[-1]


@pytest.mark.parametrize(
    ("literal", "named"),
    [("NaN", "NaN"), ("Infinity", "Infinity"), ("-Infinity", "-Infinity"), ("1e400", "1e400")],
)
def test_apply_refuses_non_finite_numbers_in_one_line(capsys, env, literal, named):
    d = new_doc(capsys, env)["doc_id"]
    write_jsonl(
        env / "nan.jsonl", ['{"type": "threshold.set", "payload": {"lambda": ' + literal + "}}"]
    )
    code, _, err = run(capsys, "apply", d, env / "nan.jsonl")
    _one_line_error(code, err, "line 1", named)
    assert run(capsys, "history", d)[1].count("\n") == 1  # nothing stored


def test_a_json_error_names_its_own_line_and_column(capsys, env):
    d = new_doc(capsys, env)["doc_id"]
    write_jsonl(env / "cut.jsonl", ['{"type": "undo", "payload": {}'])
    code, _, err = run(capsys, "apply", d, env / "cut.jsonl")
    message = _one_line_error(code, err, "line 1:", "column 31")
    assert "line 2" not in message


def test_database_urls_that_cannot_be_opened_are_one_line_errors(capsys, env):
    for url, needle in [
        ("bogus://x", "bogus://x"),
        ("not a url", "not a url"),
        ("postgresql+psycopg://nobody:secret@127.0.0.1:1/x", "cannot open the database"),
    ]:
        code, _, err = run(capsys, "docs", "--db", url)
        line = _one_line_error(code, err, needle)
        assert "secret" not in line


def test_new_names_the_image_it_cannot_read(capsys, env):
    (env / "bad.png").write_bytes(b"not an image")
    code, _, err = run(capsys, "new", env / "bad.png")
    _one_line_error(code, err, str(env / "bad.png"))


def test_apply_and_history_say_what_each_brush_did(capsys, env):
    d = new_doc(capsys, env)["doc_id"]
    write_jsonl(
        env / "ev.jsonl",
        [
            '{"type": "threshold.set", "payload": {"lambda": 0.4}}',
            '{"type": "threshold.set", "payload": {"lambda": 0.4}}',
            # across the red rectangle's top edge, and over flat ground where there is none
            '{"type": "merge.stroke", "payload": {"points": [[18, 3], [18, 9]], "radius": 3}}',
            '{"type": "merge.stroke", "payload": {"points": [[3, 44]], "radius": 1}}',
            '{"type": "undo", "payload": {}}',
        ],
    )
    code, _, err = run(capsys, "apply", d, env / "ev.jsonl")
    assert code == 0
    said = [ln.strip() for ln in err.splitlines() if ln.strip().startswith("seq ")]
    assert said[0] == "seq 2 threshold.set: threshold"
    assert said[1] == "seq 3 threshold.set: changed nothing"
    assert said[2].startswith("seq 4 merge.stroke: merge: ") and "edges changed" in said[2]
    assert "0 edges changed" not in said[2]
    assert said[3].startswith("seq 5 merge.stroke: changed nothing (no visible edge")
    assert said[4] == "seq 6 undo: undo"
    code, out, _ = run(capsys, "history", d)
    lines = out.splitlines()
    assert "→ changed nothing" in lines[2] and "→ merge: " in lines[3]
    assert "→ changed nothing (no visible edge" in lines[4]
    # from an offset, the State before it is replayed first: the same reports
    code, out, _ = run(capsys, "history", d, "--after", 3)
    assert out.splitlines() == lines[3:]
    code, out, _ = run(capsys, "history", d, "--no-reports")
    assert [ln.split("  → ")[0] for ln in lines] == out.splitlines() and "→" not in out


def test_version_and_help_on_every_option(capsys):
    import argparse

    from brushgraph import __version__
    from brushgraph.cli import build_parser

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.strip() == f"brushgraph {__version__}"
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = [
        f"{name} {a.option_strings or a.dest}"
        for name, command in sub.choices.items()
        for a in command._actions
        if not a.help and not isinstance(a, argparse._HelpAction)
    ]
    assert missing == []


def test_plot_takes_db_like_every_command_and_refuses_resume_with_dry_run(capsys, env):
    from brushgraph.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["plot", "d", "--profile", "pen-z", "--db", "sqlite:///a.db"])
    assert args.db == "sqlite:///a.db"
    old = parser.parse_args(["plot", "d", "--profile", "pen-z", "--store", "sqlite:///b.db"])
    assert old.db == "sqlite:///b.db"  # the old spelling still works, unlisted
    assert "--store" not in parser._subparsers._group_actions[0].choices["plot"].format_help()
    code, _, err = run(
        capsys, "plot", env / "in.png", "--profile", "pen-z", "--resume", "j1", "--dry-run"
    )
    _one_line_error(code, err, "--resume", "--dry-run")
