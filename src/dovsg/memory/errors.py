"""Errors of the memory store; every message names the store file and the problem."""

from __future__ import annotations

from dovsg.errors import DovsgError

SCHEMA = "dovsg.memory"
SCHEMA_VERSION = 1
"""Version of the on-disk layout this dovsg writes and the newest it reads (docs/format.md)."""


class StoreError(DovsgError):
    """A memory folder that cannot be read or written as asked."""


class CorruptStoreError(StoreError):
    """A file of the store is truncated, altered or undecodable."""


class NewerSchemaError(StoreError):
    """The store (or one version of it) was written by a newer dovsg."""
