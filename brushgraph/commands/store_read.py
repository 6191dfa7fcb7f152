"""The event-log commands that read it: ``docs`` (the documents), ``history`` (a document's
events and what each did), ``replay`` (the drawing at a seq), ``verify`` (every stored hash
re-checked) and ``export`` (a document as one portable file)."""

from __future__ import annotations

import json
import sys

from brushgraph.cli import check_count, check_output_path
from brushgraph.commands.store_common import (
    open_store,
    print_json,
    say_if_compiling,
    user_errors,
)


@user_errors
def cmd_docs(args) -> int:
    with open_store(args) as store:
        docs = store.list_documents()
    if args.json:
        for d in docs:
            print(
                json.dumps(
                    {
                        "doc_id": d.doc_id,
                        "title": d.title,
                        "head_seq": d.head_seq,
                        "created_at": d.created_at,
                    },
                    sort_keys=True,
                )
            )
        return 0
    print(f"{'doc_id':36}  {'events':>6}  {'created':19}  title")
    for d in docs:
        print(f"{d.doc_id:36}  {d.head_seq:>6}  {d.created_at[:19]:19}  {d.title}")
    return 0


def summarize(event_type: str, p: dict) -> str:
    """One line saying what an event did (for ``history``)."""
    if event_type == "document.created":
        return f"{p.get('title')!r} image {p['image_sha256'][:12]} params {json.dumps(p['params'])}"
    if event_type == "threshold.set":
        return f"λ = {p['lambda']:g}"
    if "points" in p:
        extra = f", {p['mode']}" if "mode" in p else (", shift" if p.get("shift") else "")
        return f"{len(p['points'])} points, r = {p['radius']:g}{extra}"
    if event_type == "paint.enhanced":
        return f"mask {len(p['mask_points'])} points, r = {p['radius']:g}, {p['levels']} levels"
    if event_type == "paint.configured":
        return "config " + (", ".join(f"{k}={v}" for k, v in sorted(p["config"].items())) or "{}")
    if event_type == "plot.started":
        return f"job {p['job_id']} profile {p['profile']}, {p['total_lines']} lines"
    if event_type == "plot.progress":
        return f"job {p['job_id']} line {p['line']} stroke {p['stroke']}"
    if event_type == "plot.finished":
        return f"job {p['job_id']} {p['status']}" + (f": {p['reason']}" if p["reason"] else "")
    return ""


def describe(report: dict | None) -> str:
    """What an applied event did, from the engine's report: "changed nothing (why)", or its
    action and the edges it changed ("" for events that do not reach the engine)."""
    if report is None or report.get("reason") == "not a state event":
        return ""
    if not report.get("applied", True):
        reason = report.get("reason")
        return "changed nothing" + (f" ({reason})" if reason else "")
    what = str(report.get("behaviour") or report.get("action") or report.get("type", ""))
    if report.get("undid"):
        seq, event_type = report["undid"]
        what += f" of seq {seq} ({event_type})"
    if report.get("mode"):
        what += f" {report['mode']}"
    counts = []
    if report.get("edges_added"):
        counts.append(f"{len(report['edges_added'])} edges added")
    if report.get("edges_changed") is not None:
        counts.append(f"{len(report['edges_changed'])} edges changed")
    return what + (": " + ", ".join(counts) if counts else "")


def _reports(store, doc_id: str, evs, cache_dir) -> list[dict | None]:
    """The engine's report of each of ``evs`` (consecutive stored events), by replaying them
    from the State before the first (the nearest snapshot, then the events between)."""
    from events.replay import fold_one, load_base, replay

    if not evs:
        return []
    if evs[0].seq > 1:
        r = replay(store, doc_id, evs[0].seq - 1, cache_dir=cache_dir)
        base, state = r.base, r.state
    else:
        base, state = load_base(store, store.get_document(doc_id), cache_dir), None
    reports = []
    made_by: dict[int, tuple] = {}  # id(Content) -> (Content, seq, type) of the edit that made it
    for e in evs:
        before = state
        state, _, report = fold_one(base, e, state, check=False, with_diff=False)
        if report and report.get("applied") and e.type in ("undo", "redo"):
            # an undo takes back the Content shown before it; a redo brings one back
            moved = before.content if e.type == "undo" else state.content
            if id(moved) in made_by:
                report = {**report, "undid": made_by[id(moved)][1:]}
        elif before is not None and state.content is not before.content:
            made_by[id(state.content)] = (state.content, e.seq, e.type)
        made_by = _still_reachable(made_by, state)
        reports.append(report)
    return reports


def _still_reachable(made_by: dict[int, tuple], state) -> dict[int, tuple]:
    """``made_by`` kept to the Contents ``state`` can still show (its own and its undo and redo
    stacks'): bounded by the undo depth, however long the log."""
    keep = {id(c) for c in (state.content, *state.undo_stack, *state.redo_stack)}
    return {k: v for k, v in made_by.items() if k in keep}


@user_errors
def cmd_history(args) -> int:
    check_count("--after", args.after, 0)
    check_count("--limit", args.limit, 1)
    with open_store(args) as store:
        evs = store.read(args.doc, args.after, limit=args.limit)
        if args.json:
            for e in evs:
                row = {**e.to_dict(), "chain_hash": e.chain_hash}
                print(json.dumps(row, sort_keys=True, ensure_ascii=False))
            return 0
        if args.no_reports:
            reports = [None] * len(evs)
        else:
            say_if_compiling()
            reports = _reports(store, args.doc, evs, args.cache_dir)
    for e, report in zip(evs, reports, strict=True):
        when = e.created_at[:19].replace("T", " ")
        did = describe(report)
        print(
            f"{e.seq:>6}  {when}  {e.author or '-':12}  {e.type:16}  "
            f"{summarize(e.type, e.payload)}" + (f"  → {did}" if did else "")
        )
    return 0


@user_errors
def cmd_replay(args) -> int:
    from engine.core import render_svg
    from events.replay import replay

    check_output_path(args.output, "SVG", (".svg",))
    check_count("--to", args.to, 1)
    with open_store(args) as store:  # a missing database is named before the compile notice
        say_if_compiling()
        r = replay(store, args.doc, args.to, cache_dir=args.cache_dir)
    args.output.write_text(render_svg(r.base, r.state, outline=args.outline), encoding="utf-8")
    print_json(
        {
            "doc_id": args.doc,
            "seq": r.seq,
            "state_hash": r.state_hash,
            "from_snapshot": r.snapshot_seq,
            "events_applied": r.events_applied,
            "output": str(args.output),
        }
    )
    return 0


@user_errors
def cmd_verify(args) -> int:
    from events.replay import HashMismatch, verify

    with open_store(args) as store:  # a missing database is named before the compile notice
        say_if_compiling()
        ids = [args.doc] if args.doc else [d.doc_id for d in store.list_documents()]
        failed = 0
        for doc_id in ids:
            try:
                rep = verify(store, doc_id, cache_dir=args.cache_dir)
            except HashMismatch as err:
                print(f"FAILED {err}", file=sys.stderr)
                failed += 1
                continue
            print(
                f"ok {doc_id}: {rep.events} events (hash chain intact) and {rep.snapshots} "
                f"snapshots match their hashes; head {rep.head_seq} state {rep.head_hash} "
                f"chain {rep.head_chain}"
            )
    return 1 if failed else 0


@user_errors
def cmd_export(args) -> int:
    from events.store.bundle import bundle_to_bytes

    check_output_path(args.output, "export", (".zip",))
    with open_store(args) as store:
        data = bundle_to_bytes(store.export_document(args.doc))
    args.output.write_bytes(data)
    print(f"wrote {args.output} ({len(data)} bytes)", file=sys.stderr)
    return 0
