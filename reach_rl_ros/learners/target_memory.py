"""The weights an agent keeps for the targets it is not learning for now, in bounded memory.

Each target's weights take kernels × dims × 2 float64 (≈ 640 KiB for the nodes' 10,000 kernels
in 4 dimensions). :class:`TargetMemory` keeps at most ``capacity`` of them in memory, least
recently used first out: an evicted target is written to its own file in ``folder``
(atomically, uncompressed for speed; :func:`evicted_file_name` of its key, so any key gives a
safe name) before it leaves memory, and read back (checked whole: its key, the learner's kernel
layout by digest, shapes, finite values) when its target returns; the file is then removed.
Nothing learned is lost, and :meth:`ReachingAgent.save` still writes every target, evicted or
not, into one complete weights file.

The files of one memory carry a token of their own in their names, so a second memory (the one
a load builds before it replaces this one) never overwrites this one's files; :meth:`clear`
removes them (reset, a load that replaced them, the node's shutdown). A process killed with
SIGKILL leaves its evicted files behind (everything in them is also in its last saved weights
file when it autosaves); they are never read again and may be deleted.

Without a folder (``folder=None``) nothing is evicted: the memory grows as before.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import secrets
import zipfile
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reach_rl_ros.learners.weights import (
    FLOAT,
    evicted_file_name,
    read_member,
    weights_path,
    write_array_member,
    write_atomically,
)

EVICTED_SCHEMA = "reach_rl_ros.evicted_target/1"
EVICTED_FOLDER = "evicted"
"""Subfolder of the weights folder that evicted targets are written to."""


@dataclass
class TargetRecord:
    """What is kept per target: its weights (kernels, dims, 2), path-length limit and trials."""

    weights: np.ndarray
    path_limit: int
    trials: int


def layout_digest(centers: np.ndarray, radii: np.ndarray) -> str:
    """A digest of a kernel layout: evicted files name the layout they belong to."""
    h = hashlib.sha256()
    for a in (centers, radii):
        data = np.ascontiguousarray(a, dtype=FLOAT)
        h.update(repr(data.shape).encode())
        h.update(data.tobytes())
    return h.hexdigest()


class TargetMemory:
    """Target name → :class:`TargetRecord`, at most ``capacity`` in memory (LRU), the rest in
    files. ``warn`` hears of files that could not be written or read back."""

    def __init__(self, shape: tuple[int, int, int], layout: str, capacity: int | None = None,
                 folder: str | Path | None = None,
                 warn: Callable[[str], None] | None = None) -> None:
        if capacity is not None and (isinstance(capacity, bool) or int(capacity) < 0):
            raise ValueError(f"capacity must be a non-negative number of targets, "
                             f"got {capacity!r}")
        self.shape = tuple(int(v) for v in shape)
        self.layout = layout
        self.capacity = None if capacity is None else int(capacity)
        self.folder = None if folder is None else Path(folder).expanduser()
        self._warn = warn or (lambda text: None)
        self._token = secrets.token_hex(4)
        self._records: OrderedDict[str, TargetRecord] = OrderedDict()  # oldest first
        self._files: dict[str, Path] = {}
        self._counts: dict[str, tuple[int, int]] = {}  # evicted: (path limit, trials)
        self.evictions = 0
        """Targets written out so far (for tests and logs)."""

    # -- the mapping ---------------------------------------------------------------------------
    def __contains__(self, key: object) -> bool:
        return key in self._records or key in self._files

    def __len__(self) -> int:
        return len(self._records) + len(self._files)

    def keys(self) -> list[str]:
        return [*self._records, *self._files]

    @property
    def in_memory(self) -> int:
        return len(self._records)

    @property
    def evicted(self) -> list[str]:
        return sorted(self._files)

    def put(self, key: str, record: TargetRecord) -> None:
        """Keep ``record`` as the most recently used; evict beyond the capacity."""
        self._drop_file(key)
        self._records[key] = record
        self._records.move_to_end(key)
        self.trim()

    def pop(self, key: str) -> TargetRecord | None:
        """Take ``key`` out (from memory, or read back from its file); None if unknown or if
        its file can no longer be read (warned)."""
        if key in self._records:
            return self._records.pop(key)
        if key not in self._files:
            return None
        try:
            record = self._read(key)
        except ValueError as exc:
            self._warn(f"the evicted weights of {key} are lost: {exc}")
            self._drop_file(key)
            return None
        self._drop_file(key)
        return record

    def counts(self, key: str) -> tuple[int, int]:
        """``key``'s path-length limit and trial count (an evicted target's file unread)."""
        if key in self._records:
            record = self._records[key]
            return int(record.path_limit), int(record.trials)
        return self._counts[key]

    def get(self, key: str) -> TargetRecord:
        """``key``'s record without taking it out or changing its recency (for saving);
        ValueError (and the target is dropped) if its evicted file cannot be read."""
        if key in self._records:
            return self._records[key]
        try:
            return self._read(key)
        except ValueError as exc:
            self._drop_file(key)
            raise ValueError(f"the evicted weights of {key} are lost: {exc}") from exc

    def clear(self) -> None:
        """Forget everything, removing this memory's files."""
        self._records.clear()
        for key in list(self._files):
            self._drop_file(key)
        if self.folder is not None:
            with contextlib.suppress(OSError):
                (self.folder / EVICTED_FOLDER).rmdir()  # only when empty

    def trim(self, keep: int | None = None) -> None:
        """Evict least recently used targets until at most ``keep`` (default: the capacity)
        are in memory. A target whose file cannot be written stays in memory (warned)."""
        limit = self.capacity if keep is None else keep
        if limit is None or self.folder is None:
            return
        for key in list(self._records):
            if len(self._records) <= limit:
                break
            try:
                self._write(key, self._records[key])
            except (OSError, ValueError) as exc:
                self._warn(f"could not evict {key} to {self.folder / EVICTED_FOLDER}: {exc}; "
                           f"it stays in memory ({len(self._records)} targets there)")
                return
            del self._records[key]
            self.evictions += 1

    # -- files ---------------------------------------------------------------------------------
    def _name(self, key: str) -> str:
        return f"{self._token}-{evicted_file_name(key)}"

    def _write(self, key: str, record: TargetRecord) -> None:
        assert self.folder is not None
        folder = self.folder / EVICTED_FOLDER
        folder.mkdir(parents=True, exist_ok=True)
        path = weights_path(folder, self._name(key))
        weights = np.ascontiguousarray(record.weights, dtype=FLOAT)
        if weights.shape != self.shape:
            raise ValueError(f"weights of shape {weights.shape}, expected {self.shape}")
        meta = json.dumps({"schema": EVICTED_SCHEMA, "key": key, "layout": self.layout,
                           "path_limit": int(record.path_limit), "trials": int(record.trials)})

        def members(archive: zipfile.ZipFile) -> None:
            for name, array in (("meta.npy", np.array(meta)), ("weights.npy", weights)):
                write_array_member(archive, name, array)

        write_atomically(path, members, compression=zipfile.ZIP_STORED)
        self._files[key] = path
        self._counts[key] = (int(record.path_limit), int(record.trials))

    def _read(self, key: str) -> TargetRecord:
        path = self._files[key]
        try:
            with zipfile.ZipFile(path) as archive:
                if sorted(archive.namelist()) != ["meta.npy", "weights.npy"]:
                    raise ValueError(f"{path}: not an evicted-target file")
                meta = json.loads(str(read_member(path, archive, "meta.npy", (), "text")))
                if not isinstance(meta, dict) or meta.get("schema") != EVICTED_SCHEMA:
                    raise ValueError(f"{path}: meta.schema: not {EVICTED_SCHEMA}")
                if meta.get("key") != key or meta.get("layout") != self.layout:
                    raise ValueError(f"{path}: holds another target or kernel layout")
                limit, trials = meta.get("path_limit"), meta.get("trials")
                for name, v, low in (("path_limit", limit, 1), ("trials", trials, 0)):
                    if not isinstance(v, int) or isinstance(v, bool) or v < low:
                        raise ValueError(f"{path}: meta.{name}: {v!r}")
                weights = read_member(path, archive, "weights.npy", self.shape, "float")
        except ValueError:
            raise
        except Exception as exc:  # a damaged zip fails in many ways
            raise ValueError(f"{path}: {type(exc).__name__}: {exc}") from exc
        return TargetRecord(weights, int(limit), int(trials))

    def _drop_file(self, key: str) -> None:
        path = self._files.pop(key, None)
        self._counts.pop(key, None)
        if path is not None:
            with contextlib.suppress(OSError):
                path.unlink()
