"""A labelled set: ``labels.csv`` and the rows it names.

``labels.csv`` has the columns ``file``, ``label`` (chair | non_chair) and optionally
``category``, ``seat_kind`` and ``up_x, up_y, up_z`` (the true up vector in the mesh frame);
``file`` is relative to the folder or absolute.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

from ..io import InputError

__all__ = ["DatasetRow", "read_labels"]


@dataclass(frozen=True)
class DatasetRow:
    """One labelled object: ``file`` as written in labels.csv, ``path`` resolved."""

    file: str
    path: str
    label: str
    category: str = ""
    seat_kind: str = ""
    up_true: tuple | None = None


def read_labels(dataset: str | os.PathLike) -> list[DatasetRow]:
    """Rows of ``DATASET/labels.csv`` (or of a labels CSV given directly)."""
    d = Path(dataset)
    csv_path = d / "labels.csv" if d.is_dir() else d
    if not csv_path.exists():
        raise InputError(f"{dataset}: no labels.csv found")
    base = csv_path.parent
    rows = []
    with csv_path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = {"file", "label"} - set(reader.fieldnames or [])
        if missing:
            raise InputError(f"{csv_path}: missing column(s) {', '.join(sorted(missing))}")
        for i, r in enumerate(reader, start=2):
            label = (r.get("label") or "").strip()
            if label not in ("chair", "non_chair"):
                raise InputError(f"{csv_path}:{i}: label must be chair or non_chair, not {label!r}")
            f = (r.get("file") or "").strip()
            path = f if os.path.isabs(f) else str(base / f)
            up = None
            if all((r.get(k) or "").strip() for k in ("up_x", "up_y", "up_z")):
                try:
                    up = tuple(float(r[k]) for k in ("up_x", "up_y", "up_z"))
                except ValueError:
                    raise InputError(f"{csv_path}:{i}: up_x/up_y/up_z must be numbers") from None
            rows.append(DatasetRow(f, path, label, (r.get("category") or "").strip(),
                                   (r.get("seat_kind") or "").strip(), up))
    files = [r.file for r in rows]
    if len(set(files)) != len(files):
        raise InputError(f"{csv_path}: duplicate file entries")
    return rows
