"""Atomic file output: write to a temporary file in the target folder, then rename.

Temporary files are named ``.<target name>.dosctl-<pid>-<random>.tmp``, so a later run can
recognise the leftovers of a process that was killed mid-write (:func:`remove_stale_temporaries`)
without touching the temporaries of a run that is still alive. Files are created with the usual
permissions (``0o666`` masked by the process umask), as :func:`open` would create them.
"""

from __future__ import annotations

import hashlib
import os
import re
import secrets
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

__all__ = [
    "LOCK_SUFFIX",
    "TEMP_PATTERN",
    "output_lock",
    "prepare_output_folder",
    "remove_stale_temporaries",
    "save_figure_atomic",
    "sha256_file",
    "write_atomic",
    "write_probe",
    "write_text_atomic",
]

#: Names of dosctl's temporary files: ``.<target>.dosctl-<pid>-<token>.tmp``.
TEMP_PATTERN = re.compile(r"^\.(?P<target>.+)\.dosctl-(?P<pid>\d+)-[0-9a-f]+\.tmp$")


def _temp_path(target: Path) -> Path:
    return target.with_name(f".{target.name}.dosctl-{os.getpid()}-{secrets.token_hex(4)}.tmp")


def write_atomic(path: str | Path, writer: Callable[[IO[Any]], None], *, binary: bool) -> Path:
    """Call ``writer(handle)`` on a temporary file beside ``path``, then rename it to ``path``.

    A reader never sees a half-written file, and a failure leaves any old file untouched. The
    temporary file is named after :data:`TEMP_PATTERN` and created with mode ``0o666`` masked by
    the umask (not ``mkstemp``'s ``0o600``).

    Parameters
    ----------
    path : str or Path
        The file to write; its folder is created if missing.
    writer : callable
        Called once with the open handle.
    binary : bool
        Open the handle in binary mode (else text, UTF-8).

    Returns
    -------
    Path
        ``path``.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    while True:
        tmp = _temp_path(target)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:  # pragma: no cover - a 32-bit token collision
            continue
    try:
        with os.fdopen(fd, "wb" if binary else "w", encoding=None if binary else "utf-8") as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return target


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`write_atomic`)."""

    def _write(fh: IO[Any]) -> None:
        fh.write(text)

    return write_atomic(path, _write, binary=False)


def save_figure_atomic(fig: Any, path: str | Path, **kwargs: Any) -> Path:
    """Save a matplotlib figure to ``path`` atomically (format from the suffix)."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    return write_atomic(path, lambda fh: fig.savefig(fh, format=fmt, **kwargs), binary=True)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Remove dosctl's temporary files in ``folder`` left by processes that no longer run.

    Only names matching :data:`TEMP_PATTERN` whose process id is not alive are removed; the
    temporaries of a live process (this one included) are kept.

    Parameters
    ----------
    folder : str or Path
        The folder to clean (nothing happens if it does not exist).

    Returns
    -------
    list of Path
        The files removed.
    """
    root = Path(folder)
    if not root.is_dir():
        return []
    removed = []
    for entry in root.iterdir():
        m = TEMP_PATTERN.match(entry.name)
        if m is None or not entry.is_file() or _alive(int(m["pid"])):
            continue
        entry.unlink(missing_ok=True)
        removed.append(entry)
    return sorted(removed)


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_probe(folder: str | Path) -> str | None:
    """Create and remove a temporary file in ``folder``: ``None`` if that works, else why not.

    The only reliable test that the files of a run can be written there (``os.access`` says
    yes for root in ``/proc``, where nothing can be created).
    """
    probe = _temp_path(Path(folder) / "write-check")
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        probe.unlink()
    except OSError as exc:
        return str(exc.strerror or exc)
    return None


def prepare_output_folder(out: Any, name: str = "out") -> Path:
    """Check (and create) an output folder before any work; remove stale temporaries in it.

    Parameters
    ----------
    out : str or Path
        The folder; created with its parents if missing.
    name : str
        The argument's name in error messages.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    OutputError
        If ``out`` is an existing file, cannot be created, or is not writable.
    """
    from ..errors import OutputError

    if isinstance(out, bool) or not isinstance(out, (str, os.PathLike)) or str(out) == "":
        raise OutputError(f"{name} must be a folder path; found {out!r}")
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{name} must be a folder; found the existing file {folder}")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"{name} must be a folder dosctl can create; cannot create {folder} "
            f"({exc.strerror or exc})"
        ) from None
    problem = write_probe(folder)
    if problem is not None:
        raise OutputError(
            f"{name} must be a writable folder; cannot write in {folder} ({problem})"
        )
    remove_stale_temporaries(folder)
    return folder


#: Suffix of the lock file that marks an output as in use by a running dosctl process.
LOCK_SUFFIX = ".dosctl.lock"


def _lock_path(target: Path) -> Path:
    """The lock of ``target``: ``DIR/.dosctl.lock`` (a folder) or ``.<name>.dosctl.lock``."""
    if target.is_dir():
        return target / LOCK_SUFFIX
    return target.with_name(f".{target.name}{LOCK_SUFFIX}")


def _holder(lock: Path) -> tuple[int, str] | None:
    """``(pid, started)`` recorded in ``lock``, or ``None`` if it cannot be read."""
    try:
        pid_text, _, started = lock.read_text(encoding="utf-8").partition("\n")
        return int(pid_text), started.strip()
    except (OSError, ValueError):
        return None


@contextmanager
def output_lock(target: str | Path, name: str = "out") -> Iterator[Path]:
    """Hold ``target`` (an output folder or file) for this process while the block runs.

    A lock file holding this process's id is created exclusively beside (or, for a folder,
    inside) ``target``; a second dosctl run into the same output is refused while the first
    is alive, instead of both reporting success with the last writer winning. The lock of a
    process that no longer runs (killed) is taken over. The lock is removed on exit,
    whatever the outcome.

    Parameters
    ----------
    target : str or Path
        The output folder or file (its folder must exist).
    name : str
        The argument's name in error messages.

    Yields
    ------
    Path
        The lock file.

    Raises
    ------
    OutputError
        If a live process holds the output.
    """
    from ..errors import OutputError

    lock = _lock_path(Path(target))
    stamp = f"{os.getpid()}\n{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}\n"
    for _ in range(3):
        try:
            fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            held = _holder(lock)
            if held is not None and held[0] != os.getpid() and _alive(held[0]):
                raise OutputError(
                    f"{name}: {target} is in use by another dosctl run (pid {held[0]}, started "
                    f"{held[1] or 'at an unknown time'}); wait for it to finish or choose "
                    f"another {name}"
                ) from None
            if held is not None and held[0] == os.getpid():
                raise OutputError(
                    f"{name}: {target} is already in use by this process; choose another {name}"
                ) from None
            lock.unlink(missing_ok=True)  # left by a process that no longer runs
            continue
        except OSError as exc:
            raise OutputError(
                f"{name} must be writable; cannot create the lock {lock} ({exc.strerror or exc})"
            ) from None
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(stamp)
        break
    else:  # pragma: no cover - three races lost in a row
        raise OutputError(f"{name}: could not lock {target}; another run keeps taking it")
    try:
        yield lock
    finally:
        held = _holder(lock)
        if held is not None and held[0] == os.getpid():
            lock.unlink(missing_ok=True)
