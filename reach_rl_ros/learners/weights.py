"""Weight files: a learner's kernel layout and the weights of every target it knows, as .npz
(never pickle), checked whole before anything is used.

Where they live: every weights file is a plain file name inside one folder, the node's
``weights_dir`` (:func:`weights_dir_for`: by default a per-node folder under the ROS home,
``$ROS_HOME`` or ``~/.ros``, so two learners never share a file by default).
:func:`weights_path` joins the two and refuses a name with path separators or ``..`` and a
symlink that leads out of the folder, for reading and writing alike.

The format (schema ``reach_rl_ros.weights/1``): a zip of four .npy members, ``meta`` (a JSON
text: schema, dims, kernels, current_target, targets, path_limits, trials; exactly these),
``centers`` (kernels, dims) and ``radii`` (kernels,) of the kernel layout, and ``weights``
(targets, kernels, dims, 2), all float64 and finite. :func:`read_weights` checks all of it
(every header before any data is read, so a file cannot make it allocate more than its
metadata says) and raises ValueError naming the file and the field.

:func:`write_weights` is atomic (a temporary file beside the destination, flushed to disk,
then renamed over it), so a crash or ``kill -9`` while saving leaves the previous file or the
new one, never a broken one; it streams the weights one target at a time, so saving many
targets never holds them all in memory at once.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import re
import zipfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from reach_rl_ros.config import KernelConfig
from reach_rl_ros.config.validation import ConfigError, plain_name_problem
from reach_rl_ros.core.kernels import KernelLayout

WEIGHTS_SCHEMA = "reach_rl_ros.weights/1"
META_FIELDS = ("schema", "dims", "kernels", "current_target", "targets", "path_limits",
               "trials")
"""The metadata fields of a weights file: all of them, no others."""
MEMBERS = ("meta.npy", "centers.npy", "radii.npy", "weights.npy")
MAX_META_BYTES = 64 * 1024 * 1024
"""Longest metadata text read (a JSON list of up to a million target names fits)."""
ROS_HOME_FOLDER = "reach_rl_ros"
FLOAT = np.dtype("<f8")


def target_key(position: np.ndarray, resolution: float) -> str:
    """The name weights are kept under for a target position (metres, rounded per axis to
    ``resolution``): nearby positions share one."""
    cells = np.round(np.asarray(position, dtype=float) / resolution).astype(np.int64)
    return "target@" + ",".join(f"{c * resolution:.4g}" for c in cells.tolist())


# -- where files live ---------------------------------------------------------------------------
def ros_home(environ: Mapping[str, str] | None = None) -> Path:
    """The ROS home folder: ``$ROS_HOME`` when set, else ``~/.ros`` (as rcutils decides)."""
    env = os.environ if environ is None else environ
    configured = env.get("ROS_HOME", "")
    return Path(configured).expanduser() if configured else Path("~/.ros").expanduser()


def weights_dir_for(configured: str, node_name: str,
                    environ: Mapping[str, str] | None = None) -> Path:
    """A node's weights folder: ``configured`` (``~`` expanded) or, when empty, the per-node
    default ``<ROS home>/reach_rl_ros/<namespace>/<name>`` of its fully qualified name
    (``/robot1/learner`` → ``~/.ros/reach_rl_ros/robot1/learner``)."""
    if configured:
        return Path(configured).expanduser()
    parts = [p for p in str(node_name).split("/") if p]
    if not parts or any(p in (".", "..") for p in parts):
        raise ValueError(f"cannot derive a weights folder from the node name {node_name!r}")
    return ros_home(environ).joinpath(ROS_HOME_FOLDER, *parts)


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def weights_path(directory: str | Path, name: str) -> Path:
    """The file ``name`` in ``directory``, symlinks resolved; ValueError for a name that is not
    a plain file name or that resolves outside the directory (a symlink out of it)."""
    problem = plain_name_problem(name)
    if problem is not None:
        raise ValueError(f"weights file name {problem}")
    folder = Path(directory).expanduser().resolve()
    candidate = folder / name
    resolved = candidate.resolve()
    if not _inside(resolved.parent, folder) or resolved == folder:
        raise ValueError(f"{candidate} resolves to {resolved}, outside the weights folder "
                         f"{folder}: refused")
    return resolved


def evicted_file_name(key: str) -> str:
    """A safe file name for a target's evicted weights: readable characters of the key and a
    digest of all of it (keys come from files too and may contain anything)."""
    readable = re.sub(r"[^A-Za-z0-9.,@_+-]", "_", key)[:80]
    digest = hashlib.sha256(key.encode("utf-8", "surrogatepass")).hexdigest()[:16]
    return f"{readable}-{digest}.npz"


# -- writing ------------------------------------------------------------------------------------
def write_array_member(archive: zipfile.ZipFile, name: str, array: np.ndarray) -> None:
    """One .npy member (never pickled) of a zip being written."""
    with archive.open(name, "w", force_zip64=True) as member:
        np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)


def _write_weights_member(archive: zipfile.ZipFile, shape: tuple[int, ...],
                          blocks: Iterable[np.ndarray]) -> None:
    """The weights array written block by block (one target each) under one .npy header."""
    header = {"descr": np.lib.format.dtype_to_descr(FLOAT), "fortran_order": False,
              "shape": shape}
    per_block = int(np.prod(shape[1:], dtype=np.int64))
    written = 0
    with archive.open("weights.npy", "w", force_zip64=True) as member:
        np.lib.format.write_array_header_2_0(member, header)
        for block in blocks:
            data = np.ascontiguousarray(block, dtype=FLOAT)
            if data.size != per_block:
                raise ValueError(f"a target's weights have {data.size} values, expected "
                                 f"{per_block}")
            member.write(data.tobytes())
            written += 1
    if written != shape[0]:
        raise ValueError(f"{written} targets' weights written, expected {shape[0]}")


def _open_exclusive(path: Path) -> IO[bytes]:
    """A new file at ``path`` (a stale one removed first), never following a symlink there."""
    with contextlib.suppress(FileNotFoundError):
        path.unlink()
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    return os.fdopen(os.open(path, flags, 0o644), "wb")


def write_weights(path: str | Path, meta: dict[str, Any], centers: np.ndarray,
                  radii: np.ndarray, weights: np.ndarray | Iterable[np.ndarray],
                  count: int | None = None) -> None:
    """Write a weights file atomically: beside the destination, flushed, then renamed, so a
    crash while saving never leaves a half-written file in place of a good one.

    ``weights`` is the (targets, kernels, dims, 2) array, or an iterable of one (kernels, dims,
    2) block per target (then ``count`` is the number of targets): written as it comes.
    """
    centers = np.asarray(centers, dtype=FLOAT)
    radii = np.asarray(radii, dtype=FLOAT)
    if isinstance(weights, np.ndarray):
        count, blocks = weights.shape[0], iter(weights)
        block_shape = weights.shape[1:]
    else:
        if count is None:
            raise ValueError("write_weights needs the number of targets with an iterable")
        blocks = iter(weights)
        block_shape = (centers.shape[0], centers.shape[1], 2)
    text = json.dumps({"schema": WEIGHTS_SCHEMA, **meta})

    def members(archive: zipfile.ZipFile) -> None:
        write_array_member(archive, "meta.npy", np.array(text))
        write_array_member(archive, "centers.npy", centers)
        write_array_member(archive, "radii.npy", radii)
        _write_weights_member(archive, (int(count), *block_shape), blocks)

    write_atomically(Path(path), members)


def write_atomically(out: Path, members: Callable[[zipfile.ZipFile], None],
                     compression: int = zipfile.ZIP_DEFLATED) -> None:
    """A zip written by ``members`` to ``out``: into ``<out>.tmp`` (opened afresh, never
    through a symlink), flushed to disk, renamed over ``out``; the temporary file is removed
    if anything fails (an interrupt included)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    try:
        with _open_exclusive(tmp) as raw:
            with zipfile.ZipFile(raw, "w", compression=compression) as archive:
                members(archive)
            raw.flush()
            os.fsync(raw.fileno())
        tmp.replace(out)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        # zipfile masks an interrupt (Ctrl-C) with its own error
        if isinstance(exc, ValueError) and isinstance(exc.__context__, KeyboardInterrupt):
            raise exc.__context__ from None
        raise
    _sync_folder(out.parent)


def _sync_folder(folder: Path) -> None:
    """Make the rename durable (a power cut after it keeps the new file)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# -- reading ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WeightsFile:
    """The contents of a weights file written by :meth:`ReachingAgent.save`, checked."""

    path: Path
    meta: dict
    centers: np.ndarray
    radii: np.ndarray
    weights: np.ndarray
    """(targets, kernels, dims, 2), in the order of :attr:`targets`."""

    @property
    def targets(self) -> list[str]:
        return list(self.meta["targets"])

    @property
    def path_limits(self) -> list[int]:
        return list(self.meta["path_limits"])

    @property
    def trials(self) -> list[int]:
        return list(self.meta["trials"])

    @property
    def dims(self) -> int:
        return int(self.meta["dims"])

    def kernel_config(self) -> KernelConfig:
        return KernelConfig(**self.meta["kernels"])

    def layout(self) -> KernelLayout:
        return KernelLayout(self.centers, self.radii)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def check_meta(source: Path, meta: Any) -> dict:
    """Every metadata field: present, no others, of its type, lengths equal to the targets'."""
    if not isinstance(meta, dict):
        raise ValueError(f"{source}: meta: expected a JSON object, got {type(meta).__name__}")
    if meta.get("schema") != WEIGHTS_SCHEMA:
        raise ValueError(f"{source}: meta.schema: unknown schema {meta.get('schema')!r} "
                         f"(expected {WEIGHTS_SCHEMA!r})")
    missing = [f for f in META_FIELDS if f not in meta]
    extra = sorted(set(meta) - set(META_FIELDS))
    if missing:
        raise ValueError(f"{source}: meta: missing field(s) {', '.join(missing)}")
    if extra:
        raise ValueError(f"{source}: meta: unknown field(s) {', '.join(extra)}")
    dims = meta["dims"]
    if not _is_int(dims) or not 1 <= dims <= 64:
        raise ValueError(f"{source}: meta.dims: expected an integer in [1, 64], got {dims!r}")
    kernels = meta["kernels"]
    names = [f.name for f in dataclasses.fields(KernelConfig)]
    if not isinstance(kernels, dict):
        raise ValueError(f"{source}: meta.kernels: expected an object, got {kernels!r}")
    missing = [n for n in names if n not in kernels]
    extra = sorted(set(kernels) - set(names))
    if missing or extra:
        raise ValueError(f"{source}: meta.kernels: missing {missing or 'none'}, unknown "
                         f"{extra or 'none'} (expected exactly {', '.join(names)})")
    if not _is_int(kernels["count"]):
        raise ValueError(f"{source}: meta.kernels.count: expected an integer, got "
                         f"{kernels['count']!r}")
    try:
        KernelConfig(**kernels)
    except (ConfigError, TypeError, ValueError) as exc:
        raise ValueError(f"{source}: meta.kernels: {exc}") from exc
    targets = meta["targets"]
    if not isinstance(targets, list) or not targets:
        raise ValueError(f"{source}: meta.targets: expected a non-empty list of names, got "
                         f"{type(targets).__name__}")
    for i, key in enumerate(targets):
        if not isinstance(key, str) or not key or len(key) > 1000:
            raise ValueError(f"{source}: meta.targets[{i}]: expected a non-empty name of at "
                             f"most 1000 characters, got {key!r:.60}")
    if len(set(targets)) != len(targets):
        raise ValueError(f"{source}: meta.targets: names repeat")
    current = meta["current_target"]
    if not isinstance(current, str) or current not in targets:
        raise ValueError(f"{source}: meta.current_target: {current!r:.60} is not among its "
                         "targets")
    for name, minimum in (("path_limits", 1), ("trials", 0)):
        values = meta[name]
        if not isinstance(values, list) or len(values) != len(targets):
            got = len(values) if isinstance(values, list) else type(values).__name__
            raise ValueError(f"{source}: meta.{name}: expected a list of {len(targets)} "
                             f"integers (one per target), got {got}")
        for i, v in enumerate(values):
            if not _is_int(v) or v < minimum or v > 2**62:
                raise ValueError(f"{source}: meta.{name}[{i}]: expected an integer >= "
                                 f"{minimum}, got {v!r}")
    return meta


def read_member(source: Path, archive: zipfile.ZipFile, name: str,
                 shape: tuple[int, ...] | None, kind: str) -> np.ndarray:
    """One .npy member: its header checked (dtype, shape) before its data is read."""
    field = name.removesuffix(".npy")
    with archive.open(name) as member:
        version = np.lib.format.read_magic(member)
        if version == (1, 0):
            got_shape, fortran, dtype = np.lib.format.read_array_header_1_0(member)
        elif version == (2, 0):
            got_shape, fortran, dtype = np.lib.format.read_array_header_2_0(member)
        else:
            raise ValueError(f"{source}: {field}: unsupported .npy version {version}")
        if kind == "text":
            if dtype.kind != "U" or got_shape != () or dtype.itemsize > MAX_META_BYTES:
                raise ValueError(f"{source}: {field}: expected one text, got {dtype} "
                                 f"{got_shape}")
        elif dtype != FLOAT:
            raise ValueError(f"{source}: {field}: expected float64 values, got {dtype}")
        if shape is not None and got_shape != shape:
            raise ValueError(f"{source}: {field}: shape {got_shape} does not match its "
                             f"metadata (expected {shape})")
        if fortran:
            raise ValueError(f"{source}: {field}: Fortran order is not written by "
                             "reach_rl_ros")
        size = int(np.prod(got_shape, dtype=np.int64)) * dtype.itemsize
        data = member.read(size)
        if len(data) != size:
            raise ValueError(f"{source}: {field}: {len(data)} of {size} bytes")
        if member.read(1):
            raise ValueError(f"{source}: {field}: data beyond its shape")
    array = np.frombuffer(data, dtype=dtype).reshape(got_shape).copy()
    if kind == "float" and not np.all(np.isfinite(array)):
        raise ValueError(f"{source}: {field}: values are not all finite")
    return array


@contextlib.contextmanager
def open_checked(source: Path, members: Sequence[str], what: str,
                 optional: Sequence[str] = ()) -> Iterator[tuple[zipfile.ZipFile, Any]]:
    """The zip of one of our files (``what``, e.g. "reach_rl_ros weights file") with exactly
    ``members``, or those and all of ``optional`` (what an older schema lacked), and its
    meta text read as JSON; any failure inside, the reading of the other members included,
    is a ValueError naming the file (a truncated or damaged archive fails in many ways:
    BadZipFile, zlib.error, EOF)."""
    try:
        with zipfile.ZipFile(source) as archive:
            names = sorted(archive.namelist())
            if names not in (sorted(members), sorted([*members, *optional])):
                raise ValueError(f"{source} is not a {what}: it holds {names!r:.200}, "
                                 f"expected {', '.join([*members, *optional])}")
            text = read_member(source, archive, "meta.npy", (), "text")
            try:
                meta = json.loads(str(text))
            except (json.JSONDecodeError, RecursionError) as exc:
                raise ValueError(f"{source}: meta: not JSON: {exc}") from exc
            yield archive, meta
    except ValueError:
        raise
    except Exception as exc:
        raise ValueError(f"{source} is not a {what} (damaged or truncated?): "
                         f"{type(exc).__name__}: {exc}") from exc


def read_weights(path: str | Path) -> WeightsFile:
    """Read and check a weights file whole (schema, every metadata field, every array's
    header, shape, dtype and finite values); ValueError naming the file and the field."""
    source = Path(path).expanduser()
    if not source.is_file():
        raise ValueError(f"no weights file at {source}")
    try:
        size = source.stat().st_size
    except OSError as exc:
        raise ValueError(f"{source}: cannot read it: {exc}") from exc
    if size == 0:
        raise ValueError(f"{source} is not a reach_rl_ros weights file: it is empty")
    with open_checked(source, MEMBERS, "reach_rl_ros weights file") as (archive, meta):
        check_meta(source, meta)
        count, dims = meta["kernels"]["count"], meta["dims"]
        centers = read_member(source, archive, "centers.npy", (count, dims), "float")
        radii = read_member(source, archive, "radii.npy", (count,), "float")
        if np.any(radii <= 0):
            raise ValueError(f"{source}: radii: not all positive")
        weights = read_member(source, archive, "weights.npy",
                               (len(meta["targets"]), count, dims, 2), "float")
    return WeightsFile(source, meta, centers, radii, weights)

