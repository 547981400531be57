"""Weight files: a learner's kernel layout and the weights of every target it knows, as .npz
(never pickle), checked whole before anything is used."""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reach_rl_ros.config import KernelConfig
from reach_rl_ros.core.kernels import KernelLayout

WEIGHTS_SCHEMA = "reach_rl_ros.weights/1"


def target_key(position: np.ndarray, resolution: float) -> str:
    """The name weights are kept under for a target position (metres, rounded per axis to
    ``resolution``): nearby positions share one."""
    cells = np.round(np.asarray(position, dtype=float) / resolution).astype(np.int64)
    return "target@" + ",".join(f"{c * resolution:.4g}" for c in cells.tolist())


def write_weights(path: str | Path, meta: dict[str, Any], centers: np.ndarray,
                  radii: np.ndarray, weights: np.ndarray) -> None:
    """Write a weights file atomically: beside the destination, then renamed, so a crash while
    saving never leaves a half-written file in place of a good one."""
    buffer = io.BytesIO()
    try:
        np.savez_compressed(buffer, meta=np.array(json.dumps({"schema": WEIGHTS_SCHEMA, **meta})),
                            centers=centers, radii=radii, weights=weights)
    except ValueError as exc:  # zipfile masks an interrupt (Ctrl-C) with its own error
        if isinstance(exc.__context__, KeyboardInterrupt):
            raise exc.__context__ from None
        raise
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_bytes(buffer.getvalue())
    tmp.replace(out)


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

    def kernel_config(self) -> KernelConfig:
        return KernelConfig(**self.meta["kernels"])

    def layout(self) -> KernelLayout:
        return KernelLayout(self.centers, self.radii)


def read_weights(path: str | Path) -> WeightsFile:
    """Read and check a weights file (schema, shapes, finite values); ValueError if not."""
    source = Path(path).expanduser()
    if not source.is_file():
        raise ValueError(f"no weights file at {source}")
    try:
        with np.load(source, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            centers, radii = data["centers"], data["radii"]
            weights = data["weights"]
    except (OSError, KeyError, ValueError, json.JSONDecodeError) as exc:
        raise ValueError(f"{source} is not a reach_rl_ros weights file: {exc}") from exc
    if not isinstance(meta, dict) or meta.get("schema") != WEIGHTS_SCHEMA:
        schema = meta.get("schema") if isinstance(meta, dict) else None
        raise ValueError(f"{source}: unknown schema {schema!r}")
    try:
        keys = list(meta["targets"])
        kernels = KernelConfig(**meta["kernels"])
        dims = int(meta["dims"])
        if meta["current_target"] not in keys:
            raise ValueError("its current target is not among its targets")
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{source}: malformed metadata: {exc}") from exc
    if (weights.shape != (len(keys), kernels.count, dims, 2)
            or centers.shape != (kernels.count, dims) or radii.shape != (kernels.count,)):
        raise ValueError(f"{source}: arrays do not match its metadata ({len(keys)} targets, "
                         f"{kernels.count} kernels, {dims} dimensions)")
    if not np.all(np.isfinite(weights)):
        raise ValueError(f"{source}: weights are not all finite")
    return WeightsFile(source, meta, centers, radii, weights)
