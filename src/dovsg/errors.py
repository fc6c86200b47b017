"""One exception family, so callers (and the CLI) can report problems without tracebacks."""

from __future__ import annotations

from pathlib import Path


class DovsgError(Exception):
    """Base of every error dovsg raises on purpose."""


class DatasetError(DovsgError):
    """A dataset or observation folder that cannot be read as it is.

    The message always names the file (or folder) and the problem.
    """

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class ConfigError(DovsgError):
    """An unknown key, a value of the wrong type, or an unreadable config file."""
