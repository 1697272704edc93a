"""``manifest.json`` of a ``dosctl reproduce`` output folder: which run its files come from."""

from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path
from typing import Any

from ..infra._io import sha256_file, write_text_atomic

__all__ = ["MANIFEST_FORMAT"]

#: The ``format`` field of ``manifest.json``.
MANIFEST_FORMAT = "dosctl-reproduce-manifest/1"


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds").replace("+00:00", "Z")


def _manifest(base: dict[str, Any], status: str, files: list[Path], outdir: Path,
              **extra: Any) -> dict[str, Any]:
    return {
        **base,
        "status": status,
        **extra,
        "files": [
            {"name": p.relative_to(outdir).as_posix(), "sha256": sha256_file(p),
             "bytes": p.stat().st_size}
            for p in files
        ],
    }


def _write_manifest(outdir: Path, manifest: dict[str, Any]) -> Path:
    return write_text_atomic(outdir / "manifest.json", json.dumps(manifest, indent=2) + "\n")
