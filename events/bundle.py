"""The portable file of a document: one zip holding its image, its log and, when the document
has one kept, the Base it was made on (so another machine replays it without re-running the
edge detector) (``brushgraph export`` / ``import``; :meth:`events.store.Store.export_document`
gives the dict). The bytes are reproducible: the same document always exports the same file."""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Mapping
from typing import Any

from events.schema import canonical_json
from events.store_errors import StoreError

BUNDLE_FORMAT = "brushgraph-document"
BUNDLE_VERSION = 1
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # fixed, so the same document always exports the same bytes


def bundle_to_bytes(bundle: Mapping[str, Any]) -> bytes:
    """An exported document (:meth:`Store.export_document`) as one zip: ``manifest.json``,
    ``image`` and ``events.jsonl`` (one stored event per line, seq order)."""
    doc, image = bundle["document"], bundle["image"]
    manifest = {
        "format": BUNDLE_FORMAT,
        "version": BUNDLE_VERSION,
        "document": doc,
        "image": {
            "file": "image",
            "media_type": image["media_type"],
            "sha256": doc["image_sha256"],
        },
        "events": {"file": "events.jsonl", "count": len(bundle["events"])},
    }
    lines = "".join(canonical_json(e) + "\n" for e in bundle["events"])
    members = [("image", image["data"]), ("events.jsonl", lines.encode("utf-8"))]
    base = bundle.get("base")
    if base is not None:  # optional: readers of files without it prepare the Base themselves
        manifest["base"] = {
            "file": "base",
            "base_id": base["base_id"],
            "engine_version": base["engine_version"],
        }
        members.append(("base", base["data"]))
    head = ("manifest.json", json.dumps(manifest, indent=2, sort_keys=True).encode())
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in [head, *members]:
            z.writestr(zipfile.ZipInfo(name, _ZIP_TIME), data, zipfile.ZIP_DEFLATED)
    return out.getvalue()


def bundle_from_bytes(data: bytes) -> dict[str, Any]:
    """Inverse of :func:`bundle_to_bytes`; :class:`StoreError` naming what is wrong."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            manifest = json.loads(z.read("manifest.json"))
            if manifest.get("format") != BUNDLE_FORMAT:
                raise StoreError(f"not a {BUNDLE_FORMAT} file")
            if manifest.get("version") != BUNDLE_VERSION:
                raise StoreError(f"unsupported {BUNDLE_FORMAT} version {manifest.get('version')!r}")
            image = z.read(manifest["image"]["file"])
            text = z.read(manifest["events"]["file"]).decode("utf-8")
            base = None
            if "base" in manifest:
                m = manifest["base"]
                base = {
                    "base_id": str(m["base_id"]),
                    "engine_version": str(m["engine_version"]),
                    "data": z.read(m["file"]),
                }
    except (zipfile.BadZipFile, KeyError, ValueError) as err:
        raise StoreError(f"not a readable {BUNDLE_FORMAT} file: {err}") from None
    events_ = []
    for n, line in enumerate(text.splitlines(), start=1):
        try:
            events_.append(json.loads(line))
        except ValueError as err:
            raise StoreError(f"events.jsonl line {n}: {err}") from None
    if len(events_) != manifest["events"].get("count"):
        raise StoreError(f"events.jsonl has {len(events_)} events, the manifest says otherwise")
    return {
        "base": base,
        "document": manifest["document"],
        "image": {"media_type": manifest["image"]["media_type"], "data": image},
        "events": events_,
    }
