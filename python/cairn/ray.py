"""Archive mining on Ray: cairn over many images, on every CPU of a machine or a cluster.

``detect(paths_or_dataset, preset)`` builds a Ray Data pipeline: the paths are split into
blocks and each worker reads its images itself, decoding them with cairn's own decoder, so the
pixels and the hazards are exactly those of ``cairn run`` (``ray.data.read_images`` decodes
with PIL, whose JPEG decoder differs from cairn's by a grey level here and there); or a Dataset
you made, e.g. with ``ray.data.read_images(...,
include_paths=True)``, whose ``image`` arrays are used as they are), then a ``map_batches``
actor pool holds one :class:`cairn.Detector` per worker. It gives two tables:

- **images**, one row per image: ``path``, ``image``, ``width``, ``height``, ``hazards`` (kept),
  ``candidates`` (all listed), the largest kept hazard (``largest_area_px``,
  ``largest_diameter_m``, ``largest_bbox``), saliency statistics (``saliency_mean``,
  ``saliency_p99``, ``saliency_max``, ``salient_fraction``), ``error`` (null, or why the image
  was skipped) and ``record`` (the frame's JSONL record as text: nothing is lost);
- **hazards**, one row per listed hazard: ``path``, ``image``, ``index``, ``status``, ``bbox_*``,
  ``centre_u/v``, ``area_px``, ``saliency``, ``score``, ``range_m``, ``diameter_m``, ``height_m``.

With ``out=`` both are written as Parquet (``out/images/``, ``out/hazards/``).
``rank(images, by=...)`` orders images by a score: the "images of interest".

The same code runs on a local Ray (``ray.init()``) and on a cluster
(``ray.init(address="ray://head:10001")``); detection runs once (the per-image rows are
materialised in the object store, the hazards are exploded from them). Actors are restarted
and their batches retried when a worker dies, so a lost worker loses no image and duplicates no
row.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import CairnError, Detector, Preset

try:
    import ray
    import ray.data
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("cairn.ray needs Ray Data: pip install 'cairn-hazards[ray]'") from e

#: The image files cairn reads, by extension (as ``cairn run`` lists a folder).
IMAGE_EXTENSIONS = ("png", "jpg", "jpeg", "tif", "tiff", "pgm", "ppm", "pnm", "img")

#: Scores ``rank`` knows by name: columns of the images table.
SCORES = (
    "hazards",
    "candidates",
    "largest_area_px",
    "largest_diameter_m",
    "saliency_max",
    "saliency_p99",
    "saliency_mean",
    "salient_fraction",
)


# At most this many images per block of paths (a block is one task of an actor: what a lost
# worker's retry redoes). Fewer, larger blocks cost less: 44 blocks of 16 for 690 images took
# 10 % longer than 8 of 86.
_BLOCK_ROWS = 256


@dataclass
class Detections:
    """What :func:`detect` made: the two tables as Ray Datasets. ``images`` is computed (held in
    the object store); ``hazards`` is made from it when it is read or written."""

    images: ray.data.Dataset
    hazards: ray.data.Dataset

    def to_pandas(self) -> tuple[Any, Any]:
        """Both tables as pandas DataFrames (images, hazards)."""
        return self.images.to_pandas(), self.hazards.to_pandas()


def _image_row(path: str, record: dict[str, Any] | None, error: str | None) -> dict[str, Any]:
    row: dict[str, Any] = {
        "path": path,
        "image": os.path.basename(path),
        "width": 0,
        "height": 0,
        "hazards": 0,
        "candidates": 0,
        "largest_area_px": 0,
        "largest_diameter_m": float("nan"),
        "largest_bbox": [0, 0, 0, 0],
        "saliency_mean": float("nan"),
        "saliency_p99": float("nan"),
        "saliency_max": float("nan"),
        "salient_fraction": float("nan"),
        "error": error,
        "record": "",
    }
    if record is None:
        return row
    maps = record.pop("maps", {})
    kept = [h for h in record["hazards"] if h["status"] == "kept"]
    row.update(
        width=record["width"],
        height=record["height"],
        hazards=len(kept),
        candidates=len(record["hazards"]),
        record=json.dumps(record, separators=(",", ":")),
    )
    if kept:
        big = max(kept, key=lambda h: h["area_px"])
        row.update(
            largest_area_px=big["area_px"],
            largest_diameter_m=big["diameter_m"] if big["diameter_m"] is not None else float("nan"),
            largest_bbox=list(big["bbox"]),
        )
    sal = maps.get("saliency")
    if sal is not None and sal.size:
        row.update(
            saliency_mean=float(sal.mean()),
            saliency_p99=float(np.percentile(sal, 99)),
            saliency_max=float(sal.max()),
        )
    binary = maps.get("binary")
    if binary is not None and binary.size:
        row["salient_fraction"] = float(binary.mean())
    return row


class _DetectBatch:
    """The actor of the pipeline: one Detector per worker, kept for all its batches."""

    def __init__(self, preset_ron: str) -> None:
        self.detector = Detector(Preset.from_ron(preset_ron, "<cairn.ray preset>"))

    def _one(self, path: str, data: bytes | None, image: np.ndarray | None) -> dict[str, Any]:
        try:
            if image is not None:
                rec = self.detector.detect(np.ascontiguousarray(image), name=os.path.basename(path))
            elif data is None and "://" in path:
                rec = self.detector.detect_file(path, data=_read_uri(path))
            else:
                # A local path: the engine reads it, as `cairn run` does.
                rec = self.detector.detect_file(path, data=data)
            return _image_row(path, rec, None)
        except (CairnError, OSError) as e:
            return _image_row(path, None, str(e))

    def __call__(self, batch: dict[str, np.ndarray]) -> dict[str, list[Any]]:
        paths = [str(p) for p in batch["path"]] if "path" in batch else None
        if "bytes" in batch:
            items = [(p, bytes(b), None) for p, b in zip(paths or [], batch["bytes"])]
        elif "image" in batch:
            images = batch["image"]
            names = paths or [f"image-{i}" for i in range(len(images))]
            items = [(p, None, img) for p, img in zip(names, images)]
        elif paths is not None:
            items = [(p, None, None) for p in paths]
        else:
            raise CairnError("cairn.ray.detect: the dataset has no `path`, `bytes` or `image` column")
        rows = [self._one(*it) for it in items]
        return {k: [r[k] for r in rows] for k in rows[0]} if rows else {}


def _read_uri(uri: str) -> bytes:
    """The bytes of a file on any filesystem pyarrow knows (s3://, gs://, hdfs:// …)."""
    import pyarrow.fs

    fs, inner = pyarrow.fs.FileSystem.from_uri(uri)
    with fs.open_input_file(inner) as f:
        return f.read()


def _hazard_rows(row: dict[str, Any]) -> list[dict[str, Any]]:
    if not row["record"]:
        return []
    out = []
    for i, h in enumerate(json.loads(row["record"])["hazards"]):
        x, y, w, hh = h["bbox"]
        cam = h.get("position_cam_m") or [None, None, None]
        out.append(
            {
                "path": row["path"],
                "image": row["image"],
                "index": i,
                "status": h["status"],
                "bbox_x": x,
                "bbox_y": y,
                "bbox_w": w,
                "bbox_h": hh,
                "centre_u": h["centre_px"][0],
                "centre_v": h["centre_px"][1],
                "area_px": h["area_px"],
                "saliency": h["saliency"],
                "score": h.get("score"),
                "range_m": h["range_m"],
                "diameter_m": h["diameter_m"],
                "height_m": h["height_m"],
                "x_cam_m": cam[0],
                "y_cam_m": cam[1],
                "z_cam_m": cam[2],
            }
        )
    return out


def _hazard_schema() -> Any:
    import pyarrow as pa

    text, whole, real = pa.string(), pa.int64(), pa.float64()
    return pa.schema(
        [("path", text), ("image", text), ("index", whole), ("status", text)]
        + [(k, whole) for k in ("bbox_x", "bbox_y", "bbox_w", "bbox_h")]
        + [("centre_u", real), ("centre_v", real), ("area_px", whole), ("saliency", real), ("score", real)]
        + [(k, real) for k in ("range_m", "diameter_m", "height_m", "x_cam_m", "y_cam_m", "z_cam_m")]
    )


def _write_parquet(images: ray.data.Dataset, out: str) -> None:
    """Writes ``out/images`` and ``out/hazards``, one Parquet file of each per block of the images
    table, from this process: the blocks are already computed, and a write through Ray Data would
    start tasks (and their worker processes) for a few kilobytes a block (measured: 3.1 s against
    0.4 s for 690 images here). ``out`` is a local folder or a URI pyarrow knows."""
    import pyarrow as pa
    import pyarrow.fs
    import pyarrow.parquet as pq

    if "://" in out:
        fs, root = pyarrow.fs.FileSystem.from_uri(out)
    else:
        fs, root = pyarrow.fs.LocalFileSystem(), os.path.abspath(out)
    for name in ("images", "hazards"):
        if fs.get_file_info(pyarrow.fs.FileSelector(f"{root}/{name}", allow_not_found=True)):
            raise CairnError(f"{out}/{name}: exists and is not empty; choose another out folder")
    for name in ("images", "hazards"):
        fs.create_dir(f"{root}/{name}", recursive=True)
    image_schema = images.schema().base_schema
    hazard_schema = _hazard_schema()
    for i, ref in enumerate(images.to_arrow_refs()):
        block = ray.get(ref)
        if block.num_rows == 0:
            continue
        pq.write_table(block.select(image_schema.names).cast(image_schema), f"{root}/images/part-{i:05d}.parquet", filesystem=fs)
        rows = [h for row in block.select(["path", "image", "record"]).to_pylist() for h in _hazard_rows(row)]
        pq.write_table(pa.Table.from_pylist(rows, schema=hazard_schema), f"{root}/hazards/part-{i:05d}.parquet", filesystem=fs)


def image_paths(root: str | os.PathLike[str]) -> list[str]:
    """The image files of a folder (recursively), in name order; a file is taken as it is."""
    p = Path(root)
    if p.is_file():
        return [str(p)]
    if not p.is_dir():
        raise CairnError(f"{p}: no such file or folder")
    found = sorted(
        str(f) for f in p.rglob("*") if f.is_file() and f.suffix.lower().lstrip(".") in IMAGE_EXTENSIONS
    )
    if not found:
        raise CairnError(f"{p}: no images (looked for {', '.join(IMAGE_EXTENSIONS)})")
    return found


def detect(
    paths_or_dataset: str | os.PathLike[str] | Sequence[str | os.PathLike[str]] | ray.data.Dataset,
    preset: Preset | str | os.PathLike[str] | None = None,
    *,
    out: str | os.PathLike[str] | None = None,
    concurrency: int | None = None,
    batch_size: int = 4,
    num_cpus: float = 1,
) -> Detections:
    """Detects hazards in every image, one Detector per Ray worker.

    ``paths_or_dataset``: a folder (searched recursively), an image file, a list of files (local
    paths, or any URI Ray reads, such as ``s3://``), or a Ray Dataset with an ``image`` column
    (H×W×3 or H×W arrays) or a ``bytes`` column, and optionally ``path``. ``preset``: a Preset or
    a preset file (the default preset when omitted). ``concurrency``: actors in the pool (the
    cluster's CPUs divided by ``num_cpus`` when omitted). ``out``: a folder (or a URI pyarrow knows) to write
    ``images/`` and ``hazards/`` as Parquet into.
    """
    if preset is None:
        preset = Preset()
    elif not isinstance(preset, Preset):
        preset = Preset.load(preset)
    cpus = int(ray.cluster_resources().get("CPU", 1))
    if isinstance(paths_or_dataset, ray.data.Dataset):
        source = paths_or_dataset
        # Its read tasks need a CPU too: an actor pool holding every CPU would starve them.
        spare = 1 if cpus > 1 else 0
    else:
        if isinstance(paths_or_dataset, (str, os.PathLike)) and "://" not in str(paths_or_dataset):
            paths = image_paths(paths_or_dataset)
        elif isinstance(paths_or_dataset, (str, os.PathLike)):
            paths = [str(paths_or_dataset)]
        else:
            paths = [str(p) for p in paths_or_dataset]
            if not paths:
                raise CairnError("cairn.ray.detect: no images given")
        # The actors read the files themselves (no read stage that would need CPUs of its own);
        # the paths are split into blocks so every actor gets work (four per CPU), of at most
        # `_BLOCK_ROWS` images.
        blocks = max(1, min(len(paths), max(4 * max(cpus, 1), -(-len(paths) // _BLOCK_ROWS))))
        source = ray.data.from_items([{"path": p} for p in paths], override_num_blocks=blocks)
        spare = 0
    if concurrency is None:
        concurrency = max(1, int((cpus - spare) // max(num_cpus, 1e-9)))
    images = source.map_batches(
        _DetectBatch,
        fn_constructor_kwargs={"preset_ron": preset.to_ron()},
        batch_size=batch_size,
        batch_format="numpy",
        compute=ray.data.ActorPoolStrategy(size=concurrency),
        num_cpus=num_cpus,
        # Ray Data's defaults for actor pools: a worker that dies is restarted and its batch run
        # again (max_restarts=-1, max_task_retries=-1), so no image is lost and none counted twice.
    ).materialize()
    # Exploded from the materialised records when read or written (no second detection).
    hazards = images.flat_map(_hazard_rows)
    if out is not None:
        _write_parquet(images, str(out))
    return Detections(images=images, hazards=hazards)


def rank(
    images: Detections | ray.data.Dataset | Any,
    by: str | Callable[[Any], Any] = "hazards",
    *,
    top: int | None = 20,
    ascending: bool = False,
) -> Any:
    """Orders images by a score, best first: the images of interest.

    ``images``: what :func:`detect` returned, its images Dataset, a pandas DataFrame, or a folder
    of the images Parquet files. ``by``: a column (see :data:`SCORES`) or a function of the
    DataFrame giving one score per row (e.g. ``lambda d: d.hazards * d.saliency_p99``).
    Images that failed are left out. Returns a pandas DataFrame with a ``score`` column.
    """
    import pandas as pd

    if isinstance(images, Detections):
        df = images.images.to_pandas()
    elif isinstance(images, ray.data.Dataset):
        df = images.to_pandas()
    elif isinstance(images, (str, os.PathLike)):
        df = pd.read_parquet(images)
    else:
        df = images
    df = df[df["error"].isna()].copy()
    if callable(by):
        df["score"] = by(df)
    elif by in df.columns:
        df["score"] = df[by]
    else:
        raise CairnError(f"cairn.ray.rank: no score {by!r} (scores: {', '.join(SCORES)}, or a function)")
    df = df.sort_values(["score", "path"], ascending=[ascending, True], na_position="last")
    cols = ["path", "image", "score"] + [c for c in SCORES if c in df.columns and c != by]
    df = df[cols].reset_index(drop=True)
    return df.head(top) if top is not None else df

