"""Files written whole or not at all: a temporary file in the target's folder,
renamed over the target. If anything fails, the temporary file is removed and
the error names the file that was asked for (not the temporary one)."""

from __future__ import annotations

import os
import tempfile


def output_folder_problem(path) -> str | None:
    """Why a file cannot be written at `path` (its folder is missing or a file, or `path` is a folder), or None."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        return f"'{path}' is a folder, not a file"
    if not os.path.exists(folder):
        return f"folder '{os.path.dirname(path) or folder}' does not exist"
    if not os.path.isdir(folder):
        return f"'{os.path.dirname(path) or folder}' is a file, not a folder"
    return None


def write_bytes(path, data: bytes) -> str:
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=folder)
    except OSError as e:
        raise OSError(e.errno, f"cannot write into '{folder}': {e.strerror}", path) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except OSError as e:
        _remove(tmp)
        raise OSError(e.errno, f"cannot write: {e.strerror}", path) from None
    except BaseException:
        _remove(tmp)
        raise
    return path


def write_text(path, text: str) -> str:
    return write_bytes(path, text.encode("utf-8"))


def _remove(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass
