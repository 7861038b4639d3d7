"""An evaluation's results on disk: ``results.jsonl`` (append-only, survives being killed at
any moment) and the per-object trial scores that ``calibrate`` re-scores."""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._proc import atomic_write_bytes, to_jsonable
from ..affordance import CONTACT_LINKS
from ..io import InputError
from ..settings import Settings, SettingsError

if TYPE_CHECKING:
    from ..pipeline import Imagination

__all__ = ["ResultStore", "read_results", "read_run_settings", "save_trials"]


def read_run_settings(run_dir: Path) -> Settings:
    """The Settings a run folder was made with (its ``run.json``).  Raises InputError naming the
    file when it is missing or does not hold settings this version reads."""
    path = Path(run_dir) / "run.json"
    try:
        data = json.loads(path.read_text())["settings"]
    except FileNotFoundError:
        raise InputError(f"{path}: not found (is {run_dir} a folder written by `evaluate`?)") from None
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a run description ({exc})") from None
    try:
        return Settings.from_record(data)
    except SettingsError as exc:
        raise InputError(f"{path}: {exc}") from None


def save_trials(im: "Imagination", path: Path) -> None:
    """Per-trial raw scores of every evaluated pose (for re-scoring under other thresholds)."""
    pose_idx, q, axes, counts, thigh_z, depth, back_w, seat_w, hole_r, hollow = ([] for _ in range(10))
    for o in im.outcomes:
        for t in o.trials:
            pose_idx.append(o.index)
            q.append(t.joint_positions)
            axes.append(t.scored_axes)
            counts.append(t.contact_counts)
            thigh_z.append(t.thigh_contact_z_m)
            depth.append(t.thigh_seat_depth_m)
            back_w.append(t.back_width_m)
            seat_w.append(t.seat_width_m)
            hole_r.append(t.seat_hole_radius_m)
            hollow.append(t.seat_hollow_depth_m)
    status = np.array([o.status for o in im.outcomes])
    tops = np.array([o.top_height_m for o in im.outcomes])
    buf = io.BytesIO()
    np.savez_compressed(buf, pose_index=np.array(pose_idx, int), joint_positions=np.array(q).reshape(-1, 18),
                        scored_axes=np.array(axes).reshape(-1, 4, 3),
                        contact_counts=np.array(counts, np.int64).reshape(-1, len(CONTACT_LINKS)),
                        thigh_z=np.array(thigh_z).reshape(-1, 2), thigh_seat_depth=np.array(depth).reshape(-1, 2),
                        back_width=np.array(back_w, float).reshape(-1),
                        seat_width=np.array(seat_w, float).reshape(-1),
                        seat_hole_radius=np.array(hole_r, float).reshape(-1),
                        seat_hollow_depth=np.array(hollow, float).reshape(-1),
                        pose_status=status, top_height_m=tops,
                        n_poses=len(im.outcomes))
    atomic_write_bytes(path, buf.getvalue())


class ResultStore:
    """Append-only ``results.jsonl`` that survives being killed at any moment."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.rows: dict[str, dict] = {}
        self._recover()

    def _recover(self) -> None:
        if not self.path.exists():
            return
        raw = self.path.read_bytes()
        good, dirty = [], False
        for line in raw.split(b"\n"):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                key = row["file"]
            except (ValueError, KeyError, TypeError):
                dirty = True  # a half-written line from a killed run: redo that object
                continue
            if key in self.rows:
                dirty = True
                continue
            self.rows[key] = row
            good.append(line)
        if dirty or (raw and not raw.endswith(b"\n")):
            atomic_write_bytes(self.path, b"".join(l + b"\n" for l in good))

    def __contains__(self, file: str) -> bool:
        return file in self.rows

    def add(self, row: dict) -> None:
        if row["file"] in self.rows:
            return
        line = json.dumps(to_jsonable(row), allow_nan=False)
        with self.path.open("a") as fh:
            fh.write(line + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self.rows[row["file"]] = json.loads(line)


def read_results(out_dir: str | os.PathLike) -> list[dict]:
    return list(ResultStore(Path(out_dir) / "results.jsonl").rows.values())
