"""The versioned on-disk memory: objects, scene graph, keyframes and config (docs/format.md).

Typical use::

    from dovsg.memory import Keyframe, load_memory, save_memory
    v = save_memory("room.mem", object_map, graph, keyframes=[Keyframe.from_frame(f) ...],
                    extras={"reloc": keyframe_db.to_arrays()}, config=cfg.to_dict(),
                    message="initial map")
    snap = load_memory("room.mem")            # latest; load_memory(path, version=1) for older
    write_map("room.mem", object_map, cfg, report=summary)   # builds the graph, stores a version
"""

from dovsg.memory.codec import Keyframe
from dovsg.memory.errors import SCHEMA_VERSION, CorruptStoreError, NewerSchemaError, StoreError
from dovsg.memory.store import (
    MemoryStore,
    Snapshot,
    VersionInfo,
    load_memory,
    save_memory,
    write_map,
)

__all__ = [
    "SCHEMA_VERSION",
    "CorruptStoreError",
    "Keyframe",
    "MemoryStore",
    "NewerSchemaError",
    "Snapshot",
    "StoreError",
    "VersionInfo",
    "load_memory",
    "save_memory",
    "write_map",
]
