"""Outputs: nothing half-written, nothing overwritten unasked, nothing destroyed.

The one home of the output rules every command follows:

- :func:`check_output` refuses, before anything is read, an output that is the input,
  lies inside it or holds it (even with ``force``), an existing output unless ``force``,
  and an output whose folder cannot be written; it removes the temporary files a killed
  run left for the same output.
- Files are written to a temporary name in the destination folder and renamed into
  place (``os.replace`` is atomic on POSIX); folders are built under a temporary name
  and renamed when complete. Temporary names are ``.NAME.tmp-PID-XXXXXXXX[.SUFFIX]``:
  hidden, so that no reader takes them for output (:func:`is_temporary`), and carrying the
  writer's process id, so that the next run can tell a dead writer's leftovers from a
  live one's.
- Outputs get the permissions the umask gives (``mkstemp``/``mkdtemp`` would give 0600/0700).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import shutil
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from edgeradar_runtime import finite_or_null

from .errors import FormatError, OutputError

_TMP_RE = re.compile(r"^\..+\.(?:tmp|old)-(?P<pid>\d+)?")


def _temporary_name(path: Path, keep_suffix: bool) -> Path:
    tag = f"tmp-{os.getpid()}-{secrets.token_hex(4)}"
    if keep_suffix:  # writers that append a suffix themselves (np.save, savemat) then leave the name alone
        return path.with_name(f".{path.stem}.{tag}{path.suffix}")
    return path.with_name(f".{path.name}.{tag}")


def is_temporary(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a temporary file or folder of an unfinished (or killed) write."""
    return bool(_TMP_RE.match(Path(path).name))


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # a live process of another user
        return True
    return True


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Remove what killed runs left while writing ``path``; a live writer's files are kept."""
    path = Path(path)
    if not path.parent.is_dir():
        return []
    removed = []
    patterns = {f".{path.name}.tmp-*", f".{path.name}.old-*", f".{path.stem}.tmp-*{path.suffix}"}
    for pattern in patterns:
        for leftover in path.parent.glob(pattern):
            m = _TMP_RE.match(leftover.name)
            if m is None or (m.group("pid") and _pid_alive(int(m.group("pid")))):
                continue
            if leftover.is_dir() and not leftover.is_symlink():
                shutil.rmtree(leftover, ignore_errors=True)
            else:
                leftover.unlink(missing_ok=True)
            removed.append(leftover)
    return removed


def _overlap(out: Path, inp: Path) -> str | None:
    if out == inp:
        return "is the input"
    if inp in out.parents:
        return "lies inside the input"
    if out in inp.parents:
        return "holds the input"
    return None


def _writable_folder(path: Path) -> None:
    """Refuse a ``path`` whose folder cannot be created or written (checked on the nearest existing folder)."""
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise OutputError(f"{path}: cannot write here: {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: cannot write here: {folder} is not writable (permission denied)")


def refuse_overlap(out: str | os.PathLike, inputs: Iterable[str | os.PathLike | None], flag: str = "--out") -> None:
    """Refuse ``out`` equal to one of ``inputs``, inside one or holding one (None entries: no input)."""
    resolved = Path(out).resolve()
    for inp in inputs:
        if inp is None:
            continue
        why = _overlap(resolved, Path(inp).resolve())
        if why:
            raise OutputError(f"{out}: the output {why} ({inp}); choose another {flag}")


def check_output(out: str | os.PathLike, force: bool = False, inputs: Iterable[str | os.PathLike | None] = (),
                 flag: str = "--out", expects_file: bool = False) -> Path:
    """The rules for an output path, checked before any input is read; returns ``out`` as a Path.

    Refused: ``out`` equal to an input, inside one or holding one (never allowed, whatever
    ``force``); an existing ``out`` unless ``force``; an existing folder where the output is a
    file (``expects_file``); a folder that cannot be written.
    Temporary files a killed run left for ``out`` are removed.
    """
    out = Path(out)
    refuse_overlap(out, inputs, flag)
    if expects_file and out.is_dir():
        raise OutputError(f"{out} is a folder; {flag} takes a file's path")
    if out.exists() and not force:
        raise OutputError(f"{out} exists; choose another {flag} or pass --force")
    _writable_folder(out)
    remove_stale_temporaries(out)
    return out


def make_temporary_dir(path: str | os.PathLike) -> Path:
    """Create and return an empty temporary folder next to ``path`` (mode from the umask)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary_name(path, keep_suffix=False)
    tmp.mkdir(mode=0o777)
    return tmp


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it to ``path`` on success.

    The temporary name keeps the final suffix so that writers which append a
    suffix themselves (``np.save``, ``savemat``) do not change it. The file is
    created with the umask's permissions and keeps them through the rename.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = _temporary_name(path, keep_suffix=True)
    os.close(os.open(tmp_path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def strict_json(obj: Any, indent: int | None = 2) -> str:
    """``obj`` as strict JSON: numpy types and paths converted, NaN and infinities as ``null``.

    Where a value is undefined the producer says why beside it; this only guarantees that
    the text parses with a strict parser (``json.loads(..., parse_constant=...)`` raising).
    """
    return json.dumps(finite_or_null(obj), indent=indent, default=_json_default, allow_nan=False)


def read_json(path: str | os.PathLike, what: str) -> Any:
    """A JSON file's content; one-line :class:`FormatError` s naming the file (``what``: the kind of file)."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FormatError(f"{path}: {what} file not found") from None
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except UnicodeDecodeError:
        raise FormatError(f"{path}: not a text file (JSON expected)") from None


def write_json(path: str | os.PathLike, obj: Any) -> None:
    write_text(path, strict_json(obj) + "\n")


def write_npy(path: str | os.PathLike, array: np.ndarray) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.save(fh, array)


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def replace_dir(new: Path, path: Path) -> None:
    """Move the complete folder ``new`` to ``path``, replacing an existing one only at the end."""
    if path.exists():
        old = path.with_name(f".{path.name}.old-{os.getpid()}")
        os.replace(path, old)
        try:
            os.replace(new, path)
        except BaseException:  # interrupted between the two renames: put the previous output back
            os.replace(old, path)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(new, path)


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike, force: bool = False) -> Iterator[Path]:
    """Build a folder under a temporary name; move it to ``path`` when done.

    With ``force`` an existing ``path`` is replaced only after the new folder is
    complete, so a failed run leaves the old one untouched.
    """
    path = Path(path)
    _writable_folder(path)
    remove_stale_temporaries(path)
    tmp = make_temporary_dir(path)
    try:
        yield tmp
        if path.exists() and not force:
            raise OutputError(f"{path} exists; choose another --out or pass --force")
        replace_dir(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
