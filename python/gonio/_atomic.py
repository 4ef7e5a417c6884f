"""Outputs written whole or not at all.

A file is written to a temporary file of its own in the target's folder, then
renamed over the target (`replacing`, `write_bytes`); a folder of outputs is
built in a temporary sibling folder, then moved into place (`building_folder`).
Each call gets a unique temporary name, so concurrent writers of one path
never share one: the last rename wins and the file is always one writer's
whole output. If anything fails, Ctrl-C (KeyboardInterrupt) or SIGTERM under
the `gonio` command included (it turns SIGTERM into SystemExit), the
temporary is removed and the error names the file that was asked for (never
the temporary one).

Temporaries are named ``.{target}.{random}.gonio-tmp{.ext}``; one left behind
by a process that was killed outright (SIGKILL, power loss) is removed by the
next write to the same target once it is more than an hour old (a younger one
may belong to a writer still running).

Files get the mode the umask gives (0o666 & ~umask), as `open` gives them and
as the Rust writers do, not mkstemp's 0o600.
"""

from __future__ import annotations

import errno
import os
import secrets
import shutil
import time
from contextlib import contextmanager
from typing import BinaryIO, Iterator

#: the mark in every temporary's name (what the stale-temporary sweep looks for)
TMP_MARK = ".gonio-tmp"
#: a temporary older than this (seconds) belongs to no running writer
STALE_AFTER = 3600.0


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


def named_error(e: OSError, path: str, doing: str = "cannot write") -> OSError:
    """`e` (about a temporary, or with no file name, as ENOSPC from a write) as an
    OSError about `path`: 'cannot write: No space left on device' with filename `path`."""
    reason = e.strerror or str(e)
    return OSError(e.errno, f"{doing}: {reason}", path)


def _temporary_name(path: str, suffix: str) -> str:
    folder, name = os.path.split(os.path.abspath(path))
    return os.path.join(folder, f".{name}.{secrets.token_hex(6)}{TMP_MARK}{suffix}")


def _sweep_stale(path: str) -> None:
    """Remove temporaries of `path` older than STALE_AFTER (left by a killed writer)."""
    folder, name = os.path.split(os.path.abspath(path))
    # ours, and the ones a Rust writer makes beside ours while writing to our temporary
    heads = (f".{name}.", f"..{name}.")
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for ent in entries:
        if ent.name.startswith(heads) and TMP_MARK in ent.name:
            try:
                if now - ent.stat(follow_symlinks=False).st_mtime > STALE_AFTER:
                    if ent.is_dir(follow_symlinks=False):
                        shutil.rmtree(ent.path, ignore_errors=True)
                    else:
                        os.unlink(ent.path)
            except OSError:
                pass  # another writer's sweep got there first, or not ours to remove


def _create(path: str, suffix: str) -> tuple[int, str]:
    """A new, empty temporary file beside `path` (O_EXCL, mode 0o666 less the umask): (fd, name)."""
    for _ in range(100):
        tmp = _temporary_name(path, suffix)
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666), tmp
        except FileExistsError:
            continue
        except OSError as e:
            folder = os.path.dirname(os.path.abspath(path))
            raise named_error(e, path, f"cannot create a file in '{folder}'") from None
    raise OSError(errno.EEXIST, "cannot find a free temporary name", path)


@contextmanager
def replacing(path, suffix: str = "") -> Iterator[str]:
    """The name of a fresh temporary file beside `path`, for a writer that opens
    files by name (the Rust image writer, matplotlib); renamed over `path` when
    the block ends normally, removed otherwise. `suffix` ('.png') keeps writers
    that go by the extension happy. OSErrors inside the block name `path`."""
    path = os.fspath(path)
    _sweep_stale(path)
    fd, tmp = _create(path, suffix)
    os.close(fd)
    try:
        try:
            yield tmp
            os.replace(tmp, path)
        except OSError as e:
            raise named_error(e, path) from None
    except BaseException:
        _remove(tmp)
        raise


@contextmanager
def opened(path) -> Iterator[BinaryIO]:
    """A binary file object to write `path`'s new content into (see `replacing`)."""
    path = os.fspath(path)
    _sweep_stale(path)
    fd, tmp = _create(path, "")
    try:
        try:
            with os.fdopen(fd, "wb") as fh:
                yield fh
            os.replace(tmp, path)
        except OSError as e:
            raise named_error(e, path) from None
    except BaseException:
        _remove(tmp)
        raise


def write_bytes(path, data: bytes) -> str:
    path = os.fspath(path)
    with opened(path) as fh:
        fh.write(data)
    return path


def write_text(path, text: str) -> str:
    return write_bytes(path, text.encode("utf-8"))


@contextmanager
def building_folder(path) -> Iterator[str]:
    """A temporary sibling folder to build the folder `path` in. When the block
    ends normally its entries are moved into `path` (created if needed): an
    absent or empty `path` is replaced by one rename; entries of an existing
    `path` that the build did not make are left alone, those it did are
    replaced one by one (a rename each, which a full disk does not stop).
    When the block raises, the temporary folder is removed and `path` is as
    it was."""
    path = os.path.abspath(os.fspath(path))
    if os.path.exists(path) and not os.path.isdir(path):
        raise OSError(errno.ENOTDIR, "exists and is not a folder", path)
    parent = os.path.dirname(path)
    if not os.path.isdir(parent):
        raise OSError(errno.ENOENT, "its parent folder does not exist", path)
    _sweep_stale(path)
    for _ in range(100):
        tmp = _temporary_name(path, "")
        try:
            os.mkdir(tmp)
            break
        except FileExistsError:
            continue
        except OSError as e:
            raise named_error(e, path, f"cannot create a folder in '{parent}'") from None
    try:
        try:
            yield tmp
        except OSError as e:
            # a file being built is named where it was to be, not in the temporary folder
            name = os.fspath(e.filename) if e.filename is not None else ""
            if name == tmp or name.startswith(tmp + os.sep):
                raise OSError(e.errno, e.strerror or str(e), os.path.join(path, os.path.relpath(name, tmp))) from None
            raise
        _move_into(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _move_into(tmp: str, path: str) -> None:
    try:
        os.rename(tmp, path)  # `path` absent or an empty folder: one step
        return
    except OSError as e:
        if e.errno not in (errno.ENOTEMPTY, errno.EEXIST):
            raise named_error(e, path, "cannot move the new folder into place") from None
    for name in sorted(os.listdir(tmp)):
        src, dst = os.path.join(tmp, name), os.path.join(path, name)
        try:
            if os.path.isdir(src) and os.path.lexists(dst):
                if not os.path.isdir(dst) or os.path.islink(dst):
                    os.unlink(dst)
                    os.rename(src, dst)
                    continue
                old = _temporary_name(dst, "")
                os.rename(dst, old)
                os.rename(src, dst)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.replace(src, dst)
        except OSError as e:
            raise named_error(e, dst, "cannot move into place") from None
    os.rmdir(tmp)


def _remove(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass
