"""The versioned memory store (docs/format.md): one folder, every update a new version.

Layout::

    MEMORY/memory.json                   {"schema": "dovsg.memory", "schema_version": 1, ...}
    MEMORY/blobs/ab/<sha256>.npz|.json   content-addressed arrays and documents (shared)
    MEMORY/versions/000001/manifest.json what version 1 is made of, and what changed
    MEMORY/versions/000001/scene_graph.json   a plain copy of its graph for other tools
    MEMORY/tmp/                          staging; stale files of killed writers are swept

Writing a version: blobs first (each written to ``tmp/``, fsynced, renamed to its hash name),
then the version folder is staged in ``tmp/`` and renamed into ``versions/`` in one step. A
writer killed at any moment therefore leaves either no new version or a complete one, and the
previous versions stay loadable. Writers hold an exclusive lock on ``MEMORY/.lock``.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from numpy.typing import NDArray

import dovsg
from dovsg.graph.scene_graph import GraphError, SceneGraph
from dovsg.mapping.objects import ObjectMap
from dovsg.memory.blobs import Arrays, BlobStore, json_bytes
from dovsg.memory.codec import Keyframe, decode_objects, encode_objects
from dovsg.memory.diff import diff_counts, diff_versions
from dovsg.memory.errors import (
    SCHEMA,
    SCHEMA_VERSION,
    CorruptStoreError,
    NewerSchemaError,
    StoreError,
)

STORE_FILE = "memory.json"
MANIFEST = "manifest.json"
GRAPH_COPY = "scene_graph.json"
VERSION_SCHEMA = "dovsg.memory.version"


@dataclass
class Snapshot:
    """Everything one version holds. ``extras`` are named array bundles with JSON metadata
    (e.g. ``"reloc": KeyframeDatabase.to_arrays()``), stored as given."""

    objects: ObjectMap
    graph: SceneGraph
    keyframes: list[Keyframe] = field(default_factory=list)
    extras: dict[str, tuple[Arrays, dict[str, Any]]] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    version: int | None = None
    # where each loaded extra's arrays came from (store root, blob), so that a commit of an
    # unchanged extra reuses its blob instead of compressing hundreds of MB again to find the
    # same hash; only trusted while the very same read-only arrays are still in place
    origins: dict[int, StoredArrays] = field(default_factory=dict, repr=False, compare=False)


@dataclass(frozen=True)
class StoredArrays:
    """One loaded array bundle (made read-only) and the blob it was read from."""

    root: Path
    blob: str
    bundle: Arrays
    members: tuple[tuple[str, int], ...]

    @classmethod
    def of(cls, root: Path, blob: str, bundle: Arrays) -> StoredArrays:
        for a in bundle.values():
            a.setflags(write=False)
        return cls(root, blob, bundle, tuple(sorted((k, id(v)) for k, v in bundle.items())))

    def unchanged(self, root: Path, bundle: Arrays) -> bool:
        """``bundle`` is the loaded one, untouched, and its blob is still in ``root``."""
        return (
            bundle is self.bundle
            and root == self.root
            and tuple(sorted((k, id(v)) for k, v in bundle.items())) == self.members
            and not any(v.flags.writeable for v in bundle.values())
            and (root / self.blob).is_file()
        )


@dataclass(frozen=True)
class VersionInfo:
    version: int
    parent: int | None
    created: str
    message: str
    counts: dict[str, int]
    changes: dict[str, Any]
    report: Any

    def to_dict(self) -> dict[str, Any]:
        return {
            "version": self.version,
            "parent": self.parent,
            "created": self.created,
            "message": self.message,
            "counts": self.counts,
            "changes": self.changes,
            "report": self.report,
        }


def _read_json(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StoreError(f"{path}: missing") from None
    except OSError as exc:
        raise StoreError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise CorruptStoreError(f"{path}: corrupt JSON ({exc.msg}, line {exc.lineno})") from None


def _check_schema(doc: Any, path: Path, schema: str) -> None:
    if not isinstance(doc, dict) or doc.get("schema") != schema:
        raise CorruptStoreError(f"{path}: not a {schema} document")
    v = doc.get("schema_version")
    if not isinstance(v, int):
        raise CorruptStoreError(f"{path}: schema_version missing")
    if v > SCHEMA_VERSION:
        raise NewerSchemaError(
            f"{path}: written with schema_version {v}, but this dovsg ({dovsg.__version__}) reads "
            f"up to {SCHEMA_VERSION}; upgrade dovsg to read this memory"
        )


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class MemoryStore:
    """A memory folder. ``MemoryStore(path)`` opens one; :meth:`create` makes a new one."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        meta_path = self.root / STORE_FILE
        if not meta_path.is_file():
            raise StoreError(f"{self.root}: not a dovsg memory (no {STORE_FILE})")
        self.meta = _read_json(meta_path)
        _check_schema(self.meta, meta_path, SCHEMA)
        self.blobs = BlobStore(self.root)

    @classmethod
    def create(cls, root: str | Path, exist_ok: bool = True) -> MemoryStore:
        root = Path(root)
        if (root / STORE_FILE).is_file():
            if not exist_ok:
                raise StoreError(f"{root}: a memory already exists here")
            return cls(root)
        if root.exists() and any(root.iterdir()):
            raise StoreError(f"{root}: folder exists and is not a dovsg memory")
        (root / "versions").mkdir(parents=True, exist_ok=True)
        from dovsg.fsutil import atomic_write_bytes

        doc = {
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "created": _now(),
            "created_by": f"dovsg {dovsg.__version__}",
        }
        atomic_write_bytes(root / STORE_FILE, json_bytes(doc))
        return cls(root)

    # ---- reading ----------------------------------------------------------------------
    def versions(self) -> list[int]:
        vdir = self.root / "versions"
        if not vdir.is_dir():
            return []
        return sorted(
            int(p.name) for p in vdir.iterdir() if p.name.isdigit() and (p / MANIFEST).is_file()
        )

    def latest(self) -> int | None:
        v = self.versions()
        return v[-1] if v else None

    def _manifest(self, version: int | None) -> tuple[int, dict[str, Any]]:
        if version is None:
            version = self.latest()
            if version is None:
                raise StoreError(f"{self.root}: the memory holds no version yet")
        path = self.root / "versions" / f"{version:06d}" / MANIFEST
        if not path.is_file():
            known = self.versions()
            raise StoreError(f"{self.root}: no version {version} (versions: {_span(known)})")
        doc = _read_json(path)
        _check_schema(doc, path, VERSION_SCHEMA)
        return version, doc

    def info(self, version: int | None = None) -> VersionInfo:
        v, m = self._manifest(version)
        return VersionInfo(
            v, m.get("parent"), m.get("created", ""), m.get("message", ""), m.get("counts", {}),
            m.get("changes", {}), m.get("report"),
        )  # fmt: skip

    def history(self) -> list[VersionInfo]:
        return [self.info(v) for v in self.versions()]

    def object_records(self, version: int | None = None) -> list[dict[str, Any]]:
        _, m = self._manifest(version)
        return list(self.blobs.get_json(m["components"]["objects"]["meta"])["objects"])

    def graph(self, version: int | None = None) -> SceneGraph:
        v, m = self._manifest(version)
        try:
            return SceneGraph.from_dict(
                self.blobs.get_json(m["components"]["graph"]), f"{self.root} v{v}"
            )
        except GraphError as exc:
            raise CorruptStoreError(str(exc)) from None

    def load(self, version: int | None = None, *, keyframes: bool = True) -> Snapshot:
        """A version (the latest by default); ``keyframes=False`` skips the images."""
        v, m = self._manifest(version)
        where = f"{self.root} version {v}"
        try:
            comp = m["components"]
            omet = self.blobs.get_json(comp["objects"]["meta"])
            objects = decode_objects(self.blobs.get_arrays(comp["objects"]["arrays"]), omet, where)
            graph = self.graph(v)
            config = self.blobs.get_json(comp["config"])
            kfs = []
            if keyframes:
                for rec in comp["keyframes"]:
                    kfs.append(Keyframe.from_arrays(rec, self.blobs.get_arrays(rec["blob"]), where))
            extras, origins = {}, {}
            for name, e in comp["extras"].items():
                arrays = self.blobs.get_arrays(e["arrays"])
                origins[id(arrays)] = StoredArrays.of(self.root.resolve(), e["arrays"], arrays)
                extras[name] = (arrays, e["meta"])
        except KeyError as exc:
            raise CorruptStoreError(f"{where}: manifest lacks {exc.args[0]!r}") from None
        return Snapshot(objects, graph, kfs, extras, config, v, origins)

    # ---- writing ----------------------------------------------------------------------
    @contextmanager
    def _lock(self) -> Iterator[None]:
        with open(self.root / ".lock", "a+b") as fh:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(fh.fileno(), fcntl.LOCK_UN)

    def _sweep_tmp(self) -> None:
        """Remove what killed writers left (only called under the lock)."""
        tmp = self.root / "tmp"
        if tmp.is_dir():
            for p in tmp.iterdir():
                shutil.rmtree(p) if p.is_dir() else p.unlink(missing_ok=True)

    def commit(self, snap: Snapshot, message: str = "", report: Any = None) -> int:
        """Write ``snap`` as a new version and return its number.

        ``report`` (optional, JSON) is kept with the version, e.g. the change report of
        ``dovsg update``. What changed since the previous version is computed and stored.
        """
        snap.graph.validate()
        missing = set(snap.graph.object_ids()) - set(snap.objects.ids())
        if missing:
            raise StoreError(f"graph nodes without objects: {sorted(missing)[:5]}")
        with self._lock():
            self._sweep_tmp()
            parent = self.latest()
            version = (parent or 0) + 1
            o_arrays, o_meta = encode_objects(snap.objects)
            graph_doc = snap.graph.to_dict()
            components: dict[str, Any] = {
                "objects": {
                    "arrays": self.blobs.put_arrays(o_arrays),
                    "meta": self.blobs.put_json(o_meta),
                },
                "graph": self.blobs.put_json(graph_doc),
                "config": self.blobs.put_json(snap.config),
                "keyframes": [self._put_keyframe(k) for k in snap.keyframes],
                "extras": {
                    name: {"arrays": self._put_extra(snap, arrs), "meta": _plain(meta, name)}
                    for name, (arrs, meta) in sorted(snap.extras.items())
                },
            }
            if parent is not None:
                old_objects, old_graph = self.object_records(parent), self.graph(parent)
            else:
                old_objects, old_graph = None, None
            changes = diff_versions(old_objects, old_graph, o_meta["objects"], snap.graph)
            manifest = {
                "schema": VERSION_SCHEMA,
                "schema_version": SCHEMA_VERSION,
                "version": version,
                "parent": parent,
                "created": _now(),
                "message": message,
                "dovsg_version": dovsg.__version__,
                "counts": {
                    "objects": len(snap.objects),
                    "edges": len(snap.graph.edges),
                    "keyframes": len(snap.keyframes),
                    **diff_counts(changes),
                },
                "changes": changes,
                "report": report,
                "components": components,
            }
            self._publish(version, manifest, graph_doc)
        snap.version = version
        return version

    def _put_extra(self, snap: Snapshot, arrays: Arrays) -> str:
        origin = snap.origins.get(id(arrays))
        if origin is not None and origin.unchanged(self.root.resolve(), arrays):
            return origin.blob
        return self.blobs.put_arrays(arrays)

    def _put_keyframe(self, k: Keyframe) -> dict[str, Any]:
        # images compress poorly and dominate the size: store them uncompressed (fast)
        return {
            "id": k.id,
            "blob": self.blobs.put_arrays(k.to_arrays(), compress=False),
            "intrinsics": k.intrinsics.to_dict(),
            "meta": _plain(k.meta, f"keyframe {k.id} meta"),
        }

    def _publish(self, version: int, manifest: dict[str, Any], graph_doc: dict[str, Any]) -> None:
        stage = self.root / "tmp" / f"v{version:06d}.{os.getpid()}.{time.monotonic_ns()}"
        stage.mkdir(parents=True)
        for name, doc in ((MANIFEST, manifest), (GRAPH_COPY, graph_doc)):
            with open(stage / name, "wb") as fh:
                fh.write(json_bytes(doc))
                fh.flush()
                os.fsync(fh.fileno())
        _fsync_dir(stage)
        target = self.root / "versions" / f"{version:06d}"
        try:
            os.rename(stage, target)  # atomic; fails if the version already exists
        except OSError as exc:
            shutil.rmtree(stage, ignore_errors=True)
            raise StoreError(
                f"{target}: cannot publish version {version} ({exc.strerror})"
            ) from None
        _fsync_dir(target.parent)


def _plain(meta: Any, where: str) -> Any:
    try:
        return json.loads(json.dumps(meta))
    except (TypeError, ValueError) as exc:
        raise StoreError(f"{where} is not JSON-serialisable ({exc})") from None


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _span(vs: Sequence[int]) -> str:
    return "none" if not vs else (f"{vs[0]}..{vs[-1]}" if len(vs) > 1 else str(vs[0]))


def save_memory(
    path: str | Path,
    objects: ObjectMap,
    graph: SceneGraph,
    *,
    keyframes: Sequence[Keyframe] = (),
    extras: dict[str, tuple[dict[str, NDArray[Any]], dict[str, Any]]] | None = None,
    config: dict[str, Any] | None = None,
    message: str = "",
    report: Any = None,
) -> int:
    """Append a version to the memory at ``path`` (created if needed); returns its number."""
    store = MemoryStore.create(path)
    snap = Snapshot(objects, graph, list(keyframes), dict(extras or {}), dict(config or {}))
    return store.commit(snap, message, report)


def load_memory(
    path: str | Path, version: int | None = None, *, keyframes: bool = True
) -> Snapshot:
    """A version of the memory at ``path`` (the latest by default)."""
    return MemoryStore(path).load(version, keyframes=keyframes)


def write_map(
    path: str | Path,
    objects: ObjectMap,
    config: Any,
    *,
    keyframes: Sequence[Keyframe] = (),
    extras: dict[str, tuple[dict[str, NDArray[Any]], dict[str, Any]]] | None = None,
    report: Any = None,
    message: str = "map",
) -> int:
    """A freshly mapped room as a new version: builds its scene graph and stores everything.

    ``config`` is the :class:`~dovsg.config.Config` used (its graph rules build the graph and
    its ``to_dict()`` is stored). Returns the version number.
    """
    from dovsg.graph.build import build_graph

    store = MemoryStore.create(path)
    version = (store.latest() or 0) + 1
    graph = build_graph(objects, config, version=version)
    snap = Snapshot(objects, graph, list(keyframes), dict(extras or {}), config.to_dict())
    return store.commit(snap, message, report)
