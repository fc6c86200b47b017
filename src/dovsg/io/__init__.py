"""Dataset readers: every supported RGB-D layout, detected automatically.

>>> from dovsg.io import open_dataset
>>> scan = open_dataset("path/to/scan")          # doctest: +SKIP
>>> for frame in scan.frames("0:600:2"): ...     # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path

from dovsg.errors import DatasetError
from dovsg.io.base import DatasetReader, FrameSelection
from dovsg.io.dovsg_release import DovsgReleaseReader
from dovsg.io.native import NativeScanReader, NativeScanWriter, write_scan
from dovsg.io.replica import ReplicaReader
from dovsg.io.scannet import ScanNetReader
from dovsg.io.sevenscenes import SevenScenesReader
from dovsg.io.tum import TumReader

# Order matters only for folders that match several layouts: the native index wins.
READERS: tuple[type[DatasetReader], ...] = (
    NativeScanReader,
    SevenScenesReader,
    TumReader,
    ReplicaReader,
    ScanNetReader,
    DovsgReleaseReader,
)
FORMATS = {r.format_name: r for r in READERS}


def detect_format(path: str | Path) -> type[DatasetReader]:
    root = Path(path)
    if not root.exists():
        raise DatasetError(root, "does not exist")
    if not root.is_dir():
        raise DatasetError(root, "is a file; give the folder that holds the scan")
    if not any(root.iterdir()):
        raise DatasetError(root, "empty folder")
    for reader in READERS:
        if reader.detect(root):
            return reader
    known = "; ".join(r.description for r in READERS)
    raise DatasetError(root, f"unknown layout. Supported layouts: {known}")


def open_dataset(path: str | Path, format: str | None = None) -> DatasetReader:
    """Open a scan folder, detecting its layout unless ``format`` names one."""
    if format is None:
        return detect_format(path)(path)
    if format not in FORMATS:
        raise DatasetError(Path(path), f"unknown format {format!r}; known: {', '.join(FORMATS)}")
    return FORMATS[format](path)


__all__ = [
    "FORMATS",
    "READERS",
    "DatasetReader",
    "FrameSelection",
    "NativeScanReader",
    "NativeScanWriter",
    "detect_format",
    "open_dataset",
    "write_scan",
]
