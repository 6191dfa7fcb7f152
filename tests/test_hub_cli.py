"""`brushgraph serve` / `run-default` as a user starts them: a real process on a free port."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

from hub_support import shapes_png

ROOT = Path(__file__).resolve().parent.parent


def start(args: list[str], cwd: Path) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "brushgraph", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={k: v for k, v in os.environ.items() if k != "BRUSHGRAPH_DB"}
        | {"PYTHONPATH": str(ROOT)},
    )
    return proc, proc.stdout.readline().strip()


def stop(proc: subprocess.Popen) -> int:
    proc.send_signal(signal.SIGTERM)
    return proc.wait(30)


def test_serve_answers_http_and_stops_cleanly(tmp_path):
    db = tmp_path / "s.db"
    proc, url = start(["serve", "--db", f"sqlite:///{db}", "--port", "0"], tmp_path)
    try:
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url + "schema.json", timeout=30) as r:
            assert "split.stroke" in json.loads(r.read())["x-current-versions"]
        req = urllib.request.Request(
            url + "api/documents?max_side=64", data=shapes_png(), method="POST"
        )
        with urllib.request.urlopen(req, timeout=60) as r:
            doc = json.loads(r.read())
        assert r.status == 201 and doc["edit_token"] != doc["view_token"]
    finally:
        assert stop(proc) == 0
    assert db.is_file()


def test_run_default_prints_the_url_and_uses_var(tmp_path):
    proc, line = start(["run-default", "--port", "0"], tmp_path)
    try:
        assert line.startswith("brushgraph is running: open http://127.0.0.1:")
        url = line.split("open ", 1)[1]
        with urllib.request.urlopen(url, timeout=30) as r:
            assert b"brushgraph" in r.read()
    finally:
        assert stop(proc) == 0
    assert (tmp_path / "var" / "brushgraph.db").is_file()


def test_serve_refuses_a_bad_origin_option(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "brushgraph", "serve", "--allow-origin", "evil", "--port", "0"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=60,
    )
    assert proc.returncode == 2 and "--allow-origin" in proc.stderr
