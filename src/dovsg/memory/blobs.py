"""Content-addressed blobs: every array bundle and JSON document of the store, named by its hash.

A blob is ``blobs/<first two hex>/<sha256>.npz|.json``. The name *is* the checksum of the bytes,
so reading verifies integrity, identical content is stored once (keyframes shared by many
versions), and a blob is never rewritten. ``.npz`` files are ordinary numpy archives
(``np.load(..., allow_pickle=False)`` reads them) written deterministically: fixed member order
and timestamps, so the same arrays always give the same bytes and the same name.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.fsutil import _json_default
from dovsg.memory.errors import CorruptStoreError, StoreError

_EPOCH = (1980, 1, 1, 0, 0, 0)

Arrays = dict[str, NDArray[Any]]


def npz_bytes(arrays: Arrays, compress: bool = True) -> bytes:
    buf = io.BytesIO()
    kind = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(buf, "w", compression=kind) as zf:
        for name in sorted(arrays):
            a = np.asarray(arrays[name])
            if a.dtype.hasobject:
                raise StoreError(f"array {name!r} holds Python objects; the store keeps no pickles")
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_EPOCH)
            info.compress_type = kind
            with zf.open(info, "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.ascontiguousarray(a), allow_pickle=False)
    return buf.getvalue()


def json_bytes(doc: Any) -> bytes:
    return (json.dumps(doc, indent=1, sort_keys=True, default=_json_default) + "\n").encode("utf-8")


class BlobStore:
    """The ``blobs/`` folder of one memory store. Writes stage in ``tmp/`` and rename."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.dir = root / "blobs"
        self.tmp = root / "tmp"

    def put(self, data: bytes, ext: str) -> str:
        """Store ``data``; returns its path relative to the store root."""
        digest = hashlib.sha256(data).hexdigest()
        rel = f"blobs/{digest[:2]}/{digest}.{ext}"
        path = self.root / rel
        if path.exists():
            return rel
        path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp.mkdir(parents=True, exist_ok=True)
        tmp = self.tmp / f"{digest}.{os.getpid()}.part"
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        return rel

    def put_arrays(self, arrays: Arrays, compress: bool = True) -> str:
        return self.put(npz_bytes(arrays, compress), "npz")

    def put_json(self, doc: Any) -> str:
        return self.put(json_bytes(doc), "json")

    def read(self, rel: str) -> bytes:
        path = self.root / rel
        name = Path(rel).name.split(".")[0]
        if not rel.startswith("blobs/") or len(name) != 64:
            raise CorruptStoreError(f"{self.root}: bad blob reference {rel!r}")
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise CorruptStoreError(f"{path}: missing or unreadable ({exc.strerror})") from None
        if hashlib.sha256(data).hexdigest() != name:
            raise CorruptStoreError(f"{path}: corrupt (content does not match its checksum)")
        return data

    def get_arrays(self, rel: str) -> Arrays:
        data = self.read(rel)
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                return {k: npz[k] for k in npz.files}
        except (ValueError, OSError, zipfile.BadZipFile) as exc:
            raise CorruptStoreError(f"{self.root / rel}: not a readable .npz ({exc})") from None

    def get_json(self, rel: str) -> Any:
        data = self.read(rel)
        try:
            return json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise CorruptStoreError(f"{self.root / rel}: not valid JSON ({exc})") from None
