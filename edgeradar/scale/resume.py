"""Dataset output folders that a rerun continues: resumable, idempotent, one configuration per folder.

A run writing ``OUT`` builds it in ``.OUT.partial-<config hash>/`` next to it (hidden, so no
reader takes it for output, and not a temporary name, so the next run does not clean it away)
and renames it to ``OUT`` when every frame is written. The driver appends each finished
frame's manifest entry to the folder's journal (``.frames.jsonl``) as it arrives, so:

- a run that was interrupted, killed, or had frames fail is continued by the same command:
  a frame is skipped when its journal entry exists, the file it read has the same size and
  modification time (``source_stat``), and its output still has the recorded sha256; every
  other frame is redone;
- another configuration (method, parameters, backend, input, edgeradar version: the config
  hash) writes its own ``.OUT.partial-<other hash>/``, so two configurations' frames never mix;
- a complete ``OUT`` is refused as before unless ``--force`` (redo every frame) or ``--resume``
  (keep its frames that still match, redo the others; refused when ``OUT`` holds another
  configuration). The new ``OUT`` replaces the old one only when complete.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any

from .._io import replace_dir, strict_json
from ..errors import OutputError

JOURNAL = ".frames.jsonl"
HASH_KEY = "config_hash"


def config_hash(header: dict) -> str:
    """16 hex digits naming a configuration: what decides a frame's bytes (never the engine or the workers)."""
    return hashlib.sha256(json.dumps(json.loads(strict_json(header)), sort_keys=True).encode()).hexdigest()[:16]


def source_stat(path: str | os.PathLike) -> list[int]:
    st = os.stat(path)
    return [int(st.st_size), int(st.st_mtime_ns)]


def sources_stat(paths) -> list[list[int]]:
    """Size and modification time (ns) of every file a frame reads: what tells a rerun that its input changed."""
    return [source_stat(p) for p in paths]


def file_sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def partial_folder(out: Path, chash: str) -> Path:
    return out.with_name(f".{out.name}.partial-{chash}")


class ResumableDir:
    """The work folder of one configuration's run into ``out``; see the module docstring."""

    def __init__(self, out: str | os.PathLike, chash: str, *, force: bool = False, resume: bool = False):
        self.out = Path(out)
        self.hash = chash
        self.force, self.resume = force, resume
        self.folder = partial_folder(self.out, chash)
        self.entries: dict[str, dict] = {}
        self.continued = 0  # frames found done when the run started

    def open(self) -> "ResumableDir":
        if self.out.exists() and not (self.force or self.resume):
            raise OutputError(f"{self.out} exists; choose another --out, pass --resume to keep its frames that "
                              f"still match and redo the others, or --force to redo every frame")
        if self.force and self.folder.exists():
            shutil.rmtree(self.folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._read_journal()
        if self.resume and not self.force and self.out.is_dir():
            self._adopt_complete_output()
        self.continued = len(self.entries)
        return self

    def _read_journal(self) -> None:
        path = self.folder / JOURNAL
        if not path.is_file():
            return
        for line in path.read_text().splitlines():
            try:
                entry = json.loads(line)
                self.entries[entry["file"]] = entry
            except (ValueError, TypeError, KeyError):  # the last line of a killed driver may be cut short
                continue

    def _adopt_complete_output(self) -> None:
        """``--resume`` on a complete ``out``: link its frames into the work folder (they are checked later)."""
        manifest_path = self.out / "manifest.json"
        try:
            manifest = json.loads(manifest_path.read_text())
        except (OSError, ValueError):
            raise OutputError(f"{manifest_path}: unreadable, so --resume cannot tell which configuration made "
                              f"{self.out}; pass --force to redo every frame") from None
        if manifest.get(HASH_KEY) != self.hash:
            raise OutputError(f"{self.out} was made with another configuration (config hash "
                              f"{manifest.get(HASH_KEY)}, this run {self.hash}); --resume never mixes two; "
                              f"choose another --out or pass --force")
        for entry in manifest.get("frames", []):
            src, dst = self.out / entry["file"], self.folder / entry["file"]
            if not src.is_file() or dst.exists():
                continue
            dst.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.link(src, dst)
            except OSError:
                shutil.copy2(src, dst)
            self.record(entry)

    def finished(self, file: str, stat: list[int]) -> dict | None:
        """The entry of output ``file`` when its frame needs no work: same source file, output present, unchanged."""
        entry = self.entries.get(file)
        if entry is None or entry.get("source_stat") != stat:
            return None
        path = self.folder / entry["file"]
        if not path.is_file() or file_sha256(path) != entry.get("sha256"):
            return None
        return entry

    def record(self, entry: dict) -> None:
        """Journal a finished frame's manifest entry (keyed by its output ``file``)."""
        with open(self.folder / JOURNAL, "a") as fh:
            fh.write(json.dumps(entry) + "\n")
        self.entries[entry["file"]] = entry

    def complete(self, write_manifest: Any) -> None:
        """``write_manifest(folder)`` then rename the folder to ``out`` (replacing it only now)."""
        write_manifest(self.folder)
        (self.folder / JOURNAL).unlink(missing_ok=True)
        if self.out.exists() and not (self.force or self.resume):
            raise OutputError(f"{self.out} exists; choose another --out or pass --force")
        replace_dir(self.folder, self.out)
