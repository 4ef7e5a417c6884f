"""Which files the explorer may open: those inside the configured data folder
(no path traversal, no symlink leading out of it) and the uploads it stored
itself. BSDF dictionaries from the page name files only by reference:
"data:<path relative to the data folder>" or "upload:<id>"."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
import threading
import weakref
from collections import OrderedDict
from pathlib import Path
from typing import Any

import gonio

from .limits import Limits

_UPLOAD_ID = re.compile(r"^[0-9a-f]{20}\.[a-z0-9]{1,10}$")
# Texture / colour dictionaries a page may nest inside a BSDF: colours, and the
# core's textures that read no file.
_VALUE_TYPES = {"rgb", "spectrum"} | {t["name"] for t in gonio.plugins("texture") if all(p["kind"] != "file" for p in t["params"])}


class Forbidden(ValueError):
    """A request names a file or value the explorer does not open."""


class Files:
    def __init__(self, data_dir: str | os.PathLike | None, limits: Limits):
        self.limits = limits
        self.root = Path(data_dir).resolve(strict=True) if data_dir else None
        if self.root is not None and not self.root.is_dir():
            raise NotADirectoryError(f"--data: '{data_dir}' is not a folder")
        self._upload_dir = Path(tempfile.mkdtemp(prefix="gonio-explore-uploads-"))
        # uploads live as long as the server: removed when it is collected or the interpreter exits
        weakref.finalize(self, shutil.rmtree, str(self._upload_dir), True)
        self._uploads: OrderedDict[str, tuple[Path, str]] = OrderedDict()
        self._lock = threading.Lock()

    def public(self, text: str) -> str:
        """`text` (an error message) with the server's own paths taken out: a
        file of the data folder named relative to it, an upload by its
        reference ('upload:<id>'); no absolute path of the server is shown."""
        for folder, name in ((self._upload_dir, "upload:"), (self.root, "")):
            if folder is None:
                continue
            for form in {str(folder), os.path.realpath(folder)}:
                text = text.replace(form + os.sep, name).replace(form, "the data folder" if not name else "the uploads")
        return text

    # -- the data folder -------------------------------------------------
    def listing(self, max_entries: int = 2000) -> list[dict]:
        """Files of the data folder (recursively), relative names, sizes."""
        if self.root is None:
            return []
        out = []
        for dirpath, dirnames, filenames in os.walk(self.root, followlinks=False):
            dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
            for f in sorted(filenames):
                if f.startswith("."):
                    continue
                try:
                    p = self.resolve_data(os.path.relpath(os.path.join(dirpath, f), self.root))
                except (Forbidden, OSError):
                    continue  # a symlink out of the folder is not listed
                out.append({"ref": "data:" + p.relative_to(self.root).as_posix(), "name": p.relative_to(self.root).as_posix(), "size": p.stat().st_size})
                if len(out) >= max_entries:
                    return out
        return out

    def resolve_data(self, rel: str) -> Path:
        """An existing regular file inside the data folder, or Forbidden."""
        if self.root is None:
            raise Forbidden("no data folder is configured (start with gonio explore --data DIR)")
        if not rel or "\0" in rel or os.path.isabs(rel) or rel.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", rel):
            raise Forbidden(f"'{rel}': files are named relative to the data folder")
        if any(part == ".." for part in re.split(r"[\\/]", rel)):
            raise Forbidden(f"'{rel}': '..' is not allowed in file names")
        try:
            p = (self.root / rel).resolve(strict=True)  # follows every symlink
        except (OSError, RuntimeError):
            raise Forbidden(f"'{rel}': no such file in the data folder") from None
        if not p.is_relative_to(self.root):
            raise Forbidden(f"'{rel}': leads outside the data folder")
        if not p.is_file():
            raise Forbidden(f"'{rel}': not a regular file")
        if p.stat().st_size > self.limits.max_file:
            raise Forbidden(f"'{rel}': larger than the server's limit of {self.limits.max_file} bytes")
        return p

    # -- uploads -----------------------------------------------------------
    def store_upload(self, data: bytes, name: str) -> str:
        """Keep an uploaded file; returns its id (content hash + extension)."""
        ext = Path(name).suffix.lower().lstrip(".")
        ext = ext if re.fullmatch(r"[a-z0-9]{1,10}", ext or "") else "bin"
        uid = hashlib.sha256(data).hexdigest()[:20] + "." + ext
        path = self._upload_dir / uid
        with self._lock:
            if uid not in self._uploads:
                tmp = path.with_suffix(path.suffix + ".part")
                tmp.write_bytes(data)
                os.replace(tmp, path)
            self._uploads[uid] = (path, Path(name).name[:200])
            self._uploads.move_to_end(uid)
            while len(self._uploads) > self.limits.max_uploads:
                _, (old, _) = self._uploads.popitem(last=False)
                old.unlink(missing_ok=True)
        return uid

    def drop_upload(self, uid: str) -> None:
        with self._lock:
            item = self._uploads.pop(uid, None)
        if item:
            item[0].unlink(missing_ok=True)

    def uploads(self) -> list[dict]:
        with self._lock:
            return [{"ref": "upload:" + k, "name": v[1], "size": v[0].stat().st_size} for k, v in self._uploads.items()]

    def resolve_upload(self, uid: str) -> Path:
        with self._lock:
            item = self._uploads.get(uid) if _UPLOAD_ID.match(uid or "") else None
        if item is None:
            raise Forbidden(f"'upload:{uid}': no such upload (uploads are kept while the server runs, {self.limits.max_uploads} at most)")
        return item[0]

    def resolve_ref(self, ref: Any, where: str) -> str:
        if not isinstance(ref, str):
            raise Forbidden(f"'{where}': a file is named by a string 'data:<name>' or 'upload:<id>'")
        if ref.startswith("data:"):
            return str(self.resolve_data(ref[5:]))
        if ref.startswith("upload:"):
            return str(self.resolve_upload(ref[7:]))
        raise Forbidden(f"'{where}': files must come from the data folder ('data:<name>') or an upload ('upload:<id>'), got '{ref[:100]}'")

    # -- BSDF dictionaries -----------------------------------------------
    def resolve_bsdf(self, d: Any, where: str = "bsdf", depth: int = 0) -> dict:
        """A copy of the page's dictionary with every file reference made an
        absolute path the server checked; Forbidden for anything else that
        could name a file."""
        if depth > 8:
            raise Forbidden(f"'{where}': BSDFs nested more than 8 deep")
        if not isinstance(d, dict):
            raise Forbidden(f"'{where}': a BSDF is a dictionary with a 'type'")
        ty = d.get("type")
        if not isinstance(ty, str):
            raise ValueError(f"'{where}': a BSDF dictionary needs a 'type' string (e.g. {{\"type\": \"diffuse\"}})")
        decl = {m["name"]: m for m in gonio.models()}.get(ty)
        if decl is None:
            gonio.model(str(ty))  # raises ValueError with suggestions
        kinds = {p["name"]: p["kind"] for p in decl["params"]}
        out = {}
        for k, v in d.items():
            sub = f"{where}.{k}"
            if kinds.get(k) == "file":
                out[k] = self.resolve_ref(v, sub)
            elif isinstance(v, dict):
                if v.get("type") in _VALUE_TYPES:
                    out[k] = _plain_value(v, sub)
                elif any(m["name"] == v.get("type") for m in gonio.models()):
                    out[k] = self.resolve_bsdf(v, sub, depth + 1)
                else:
                    raise Forbidden(f"'{sub}': a nested dictionary must be a BSDF or one of {sorted(_VALUE_TYPES)}, got type {v.get('type')!r}")
            elif isinstance(v, list):
                out[k] = _plain_value(v, sub)
            else:
                out[k] = v
        return out


def _plain_value(v: Any, where: str, depth: int = 0):
    """A colour / texture value: numbers, strings, lists and value dictionaries only."""
    if depth > 4:
        raise Forbidden(f"'{where}': value nested too deep")
    if isinstance(v, dict):
        if v.get("type") not in _VALUE_TYPES:
            raise Forbidden(f"'{where}': nested dictionaries must be BSDFs or one of {sorted(_VALUE_TYPES)}")
        return {k: _plain_value(x, f"{where}.{k}", depth + 1) for k, x in v.items()}
    if isinstance(v, list):
        if len(v) > 16:
            raise Forbidden(f"'{where}': list too long")
        return [_plain_value(x, where, depth + 1) for x in v]
    return v
