"""Running the ``brushgraph`` command line in-process and reading its one error line."""

from __future__ import annotations

from brushgraph.cli import main


def one_line_error(capsys, argv: list[str], progress: bool = False) -> str:
    """Run ``brushgraph argv``; assert exit code 2, no traceback, no blank line, and that the
    error is one line on stderr (the last, after progress lines when ``progress``); return it."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse exits by itself
        code = exc.code
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert code == 2, err
    assert "" not in lines, err  # no blank line before the error (nor anywhere)
    assert "Traceback" not in err and [ln for ln in lines if "error" in ln] == lines[-1:], err
    assert progress or len(lines) == 1, err
    return lines[-1]
