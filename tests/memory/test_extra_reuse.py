"""A commit of an unchanged loaded extra reuses its blob instead of compressing it again."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dovsg.graph import build_graph
from dovsg.memory import MemoryStore, Snapshot, load_memory
from tests.memory.test_store import object_map


def _store_with_extra(root: Path) -> MemoryStore:
    store = MemoryStore.create(root)
    om = object_map()
    extra = {"xyz": np.arange(3000, dtype=np.float32).reshape(-1, 3)}
    store.commit(Snapshot(om, build_graph(om), extras={"reloc": (extra, {"ids": ["a"]})}))
    return store


def _count_puts(monkeypatch: pytest.MonkeyPatch, store: MemoryStore) -> list[int]:
    calls: list[int] = []
    real = store.blobs.put_arrays

    def counting(arrays: dict[str, Any], compress: bool = True) -> str:
        calls.append(len(arrays))
        return real(arrays, compress)

    monkeypatch.setattr(store.blobs, "put_arrays", counting)
    return calls


def test_unchanged_extra_keeps_its_blob(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    store = _store_with_extra(tmp_path / "m")
    snap = store.load()
    arrays = snap.extras["reloc"][0]
    assert not arrays["xyz"].flags.writeable  # loaded extras are read-only
    with pytest.raises(ValueError):
        arrays["xyz"][0, 0] = 1.0
    calls = _count_puts(monkeypatch, store)
    snap.version = None
    assert store.commit(snap, "again") == 2
    # only the objects' arrays were serialised again, not the extra
    assert calls == [len(store.blobs.get_arrays(_objects_blob(store, 1)))]
    m1, m2 = (_manifest(store, v)["extras"]["reloc"]["arrays"] for v in (1, 2))
    assert m1 == m2
    np.testing.assert_array_equal(
        load_memory(tmp_path / "m", 2).extras["reloc"][0]["xyz"], arrays["xyz"]
    )


def test_changed_or_foreign_extra_is_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = _store_with_extra(tmp_path / "m")
    snap = store.load()
    arrays = snap.extras["reloc"][0]
    # a replaced member is new content
    changed = {"xyz": arrays["xyz"] + 1.0}
    snap.extras["reloc"] = (changed, {"ids": ["a"]})
    snap.version = None
    store.commit(snap)
    assert (
        _manifest(store, 2)["extras"]["reloc"]["arrays"]
        != _manifest(store, 1)["extras"]["reloc"]["arrays"]
    )
    np.testing.assert_array_equal(store.load(2).extras["reloc"][0]["xyz"], changed["xyz"])
    # the same loaded arrays committed into another memory: its blob must exist there too
    other = MemoryStore.create(tmp_path / "other")
    snap1 = store.load(1)
    snap1.version = None
    other.commit(snap1)
    np.testing.assert_array_equal(
        load_memory(tmp_path / "other").extras["reloc"][0]["xyz"], snap1.extras["reloc"][0]["xyz"]
    )


def _manifest(store: MemoryStore, v: int) -> dict[str, Any]:
    import json

    path = store.root / "versions" / f"{v:06d}" / "manifest.json"
    return json.loads(path.read_text())["components"]


def _objects_blob(store: MemoryStore, v: int) -> str:
    return str(_manifest(store, v)["objects"]["arrays"])
