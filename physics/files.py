"""Atomic file writes (a reader, or an interrupted writer, never sees a partial file) and content hashes: of a
file, and of the package's own source files (``source_fingerprint``: which code wrote a result)."""

from __future__ import annotations

import hashlib
import os
import secrets
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import IO, Iterator


@contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb", **kwargs) -> Iterator[IO]:
    """Open a temporary file next to ``path`` and rename it over ``path`` when the block succeeds; on any
    error the temporary file is removed and ``path`` is left as it was."""
    path = Path(path)
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:  # created with the usual permissions (0o666 minus the umask), unlike mkstemp's 0o600
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:
            continue
    else:  # pragma: no cover
        raise OSError(f"{path}: could not create a temporary file next to it")
    try:
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes, as ``sha256sum`` prints it."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


PACKAGE_ROOT = Path(__file__).parent.parent  # flatland_ppl/, as imported (physics/ is its sub-package by a link)
SOURCE_SUFFIXES = frozenset({".py", ".c", ".h"})


def source_files(parts: tuple[str, ...], root: Path = PACKAGE_ROOT) -> list[Path]:
    """The source files (``.py``, and the C of the compiled inner loop) of ``parts``, sub-packages or modules of
    ``root`` (``("agents", "settings.py")``), in a fixed order."""
    files = []
    for part in parts:
        path = Path(root) / part
        if path.is_file():
            files.append(path)
        elif path.is_dir():
            files += sorted(p for p in path.rglob("*") if p.suffix in SOURCE_SUFFIXES and p.is_file()
                            and "__pycache__" not in p.parts)
        else:
            raise FileNotFoundError(f"{path}: no such module or package to fingerprint")
    return files


@lru_cache(maxsize=None)
def source_fingerprint(parts: tuple[str, ...], root: Path = PACKAGE_ROOT) -> str:
    """Which code computed a result: SHA-256 (16 hex digits) over the relative paths and contents of the source
    files of ``parts``. Stimulus folders (the generator), the likelihood tables' cache and an evaluation's results
    folder record it, so that what another version computed is refused or computed again, never mixed in. It
    changes with every edit, a comment's included: a cache miss costs time, a stale hit a wrong answer."""
    total = hashlib.sha256()
    for path in source_files(parts, root):
        total.update(path.relative_to(root).as_posix().encode())
        total.update(b"\0" + hashlib.sha256(path.read_bytes()).digest())
    return total.hexdigest()[:16]
