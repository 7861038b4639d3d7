"""Objects and datasets: a kind's parts, one randomly oriented mesh, a labelled set of files."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Sequence

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from .kinds import CHAIR_STYLES, KINDS, NON_CHAIR_CLASSES
from .primitives import _assemble
from .soup import Soup, SOUP_LEVEL_NAMES, SOUP_LEVELS, _soup_params, soupify

CSV_COLUMNS: tuple[str, ...] = (
    "file",
    "label",
    "seat_kind",
    "category",
    "style",
    "toy",
    "up_x",
    "up_y",
    "up_z",
    "height_m",
    "n_faces",
    "seed",
)

#: Extra last column of ``labels.csv`` (the soup level of each object), written
#: only by datasets that ask for soup, so default datasets keep their bytes.
SOUP_COLUMN = "soup"

SUPPORTED_FORMATS: tuple[str, ...] = ("obj", "ply", "stl", "glb", "off")

def make_parts(kind: str, rng: np.random.Generator) -> tuple[list[trimesh.Trimesh], float | None]:
    """The primitive parts of one object, before :func:`make_object` merges them.

    Returns the parts (boxes, cylinders, ... in the canonical frame, not yet
    moved onto the floor) and the seat height as built (None without a
    seat).  ``make_object(kind, rng)`` is these parts concatenated and
    aligned; the same ``rng`` state gives the same parts.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown kind {kind!r}; expected one of {sorted(KINDS)}")
    return KINDS[kind].build(rng)


def make_object(
    kind: str,
    rng: np.random.Generator,
    soup: str | Soup | None = "none",
    soup_rng: np.random.Generator | None = None,
) -> tuple[trimesh.Trimesh, dict]:
    """Build one object of a chair style or non-chair class.

    Parameters
    ----------
    kind : str
        One of :data:`CHAIR_STYLES` or :data:`NON_CHAIR_CLASSES`.
    rng : numpy.random.Generator
        Source of all randomness (proportions, part variants).
    soup : str or Soup
        ``"none"`` (default: the clean object, exactly as before), or a
        level of :data:`SOUP_LEVELS` (``"mild"``, ``"heavy"``) or a
        :class:`Soup`: the same object written as a triangle soup by
        :func:`soupify` (same label, bounding box within 2 mm, the seat
        surface where it was).
    soup_rng : numpy.random.Generator, optional
        Randomness of the soup; default ``rng`` (drawn after the shape, so
        the soup object is the clean object of the same ``rng`` state,
        rewritten).

    Returns
    -------
    mesh : trimesh.Trimesh
        Multi-part triangle mesh in the canonical frame: metres, ``+z`` up,
        normal use pose, lowest vertex on ``z = 0``, bounding box centred in
        ``x``-``y``; seats face ``-y``.  Parts overlap and are not unioned.
    info : dict
        ``label`` ('chair' | 'non_chair'), ``seat_kind`` ('back' |
        'backless' | 'none'), ``category``, ``style`` (= ``kind``), ``toy``
        (always False), ``height_m`` (bounding-box height along ``+z``,
        metres), ``seat_height_m`` (top of the nominal seat surface above
        the floor in metres, or None when the object has no seat),
        ``n_faces`` and ``soup`` (the level's name, or ``"custom"`` for a
        :class:`Soup`).
    """
    params = _soup_params(soup)
    parts, seat_top_m = make_parts(kind, rng)
    if params is not None:
        parts = [soupify(parts, rng if soup_rng is None else soup_rng, params)]
    mesh, z_shift_m = _assemble(parts)
    _check_valid(mesh, kind)
    label, seat_kind, category = KINDS[kind].label, KINDS[kind].seat_kind, KINDS[kind].category
    info = {
        "label": label,
        "seat_kind": seat_kind,
        "category": category,
        "style": kind,
        "toy": False,
        "height_m": float(mesh.extents[2]),
        "seat_height_m": None if seat_top_m is None else float(seat_top_m + z_shift_m),
        "n_faces": int(len(mesh.faces)),
        "soup": "none" if params is None else soup if isinstance(soup, str) else "custom",
    }
    return mesh, info


def _check_valid(mesh: trimesh.Trimesh, kind: str) -> None:
    if not np.all(np.isfinite(mesh.vertices)):
        raise RuntimeError(f"{kind}: non-finite vertices")
    if len(mesh.faces) < 12:
        raise RuntimeError(f"{kind}: only {len(mesh.faces)} faces")
    if np.any(mesh.extents <= 0.0):
        raise RuntimeError(f"{kind}: degenerate extents {mesh.extents}")


def _dataset_kinds(n: int, chair_fraction: float, rng: np.random.Generator) -> list[str]:
    """Balanced, shuffled list of kinds: round-robin within each label."""
    n_chairs = int(np.floor(n * chair_fraction + 0.5))
    n_chairs = min(max(n_chairs, 0), n)
    # A random starting offset so that small datasets do not always miss the
    # same trailing classes.
    chair_offset = int(rng.integers(len(CHAIR_STYLES)))
    other_offset = int(rng.integers(len(NON_CHAIR_CLASSES)))
    kinds = [CHAIR_STYLES[(chair_offset + i) % len(CHAIR_STYLES)] for i in range(n_chairs)]
    kinds += [NON_CHAIR_CLASSES[(other_offset + j) % len(NON_CHAIR_CLASSES)] for j in range(n - n_chairs)]
    order = rng.permutation(n)
    return [kinds[k] for k in order]


def _export_bytes(mesh: trimesh.Trimesh, file_type: str) -> bytes:
    # trimesh's glTF exporter writes node-free raw coordinates (no Y-up
    # conversion), so the round trip through trimesh.load is the identity;
    # tests/test_synthetic.py guards that assumption.
    data = mesh.export(file_type=file_type)
    if isinstance(data, str):
        data = data.encode("utf-8")
    return bytes(data)


def _fmt(x: float) -> str:
    return f"{x:.9f}"


def generate_dataset(
    out_dir: str | Path,
    n: int,
    seed: int,
    chair_fraction: float = 0.35,
    formats: Sequence[str] = ("obj", "ply", "stl", "glb", "off"),
    soup: str = "none",
    soup_fraction: float = 1.0,
) -> list[dict]:
    """Write a labelled, randomly rotated synthetic furniture dataset.

    Parameters
    ----------
    out_dir : str or Path
        Output directory; meshes go to ``out_dir/meshes/<id>.<ext>`` and the
        labels to ``out_dir/labels.csv``.
    n : int
        Number of objects.
    seed : int
        Non-negative dataset seed.  Same seed -> byte-identical files.
        Object ``i`` uses the object seed ``seed * 100003 + i``:
        ``numpy.random.SeedSequence(object_seed).spawn(2)`` gives the shape
        stream (passed to :func:`make_object` via ``default_rng``) and the
        pose stream (``Rotation.random(random_state=default_rng(...))``).
        The shuffled order of kinds comes from ``default_rng(seed)``.
    chair_fraction : float
        Fraction of chairs (rounded to the nearest count); chairs cycle over
        :data:`CHAIR_STYLES`, the rest over :data:`NON_CHAIR_CLASSES`.
    formats : sequence of str
        File formats assigned round-robin by object index (subset of
        :data:`SUPPORTED_FORMATS`).
    soup : str
        ``"none"`` (default): every object clean, and the files are exactly
        those of earlier versions.  ``"mild"`` or ``"heavy"``: objects are
        written as triangle soup (:func:`soupify`) at that level, and
        ``labels.csv`` gets a last column :data:`SOUP_COLUMN` with each
        object's level (``none`` for the clean ones).  A soup object is the
        clean object of the same seed rewritten: its soup randomness is a
        third stream, ``SeedSequence(object_seed).spawn(3)[2]``, so shapes
        and rotations stay those of the clean set.
    soup_fraction : float
        With a soup level, the fraction of objects written as soup (default
        all), rounded per label (chairs and non-chairs alike); which ones is
        drawn from ``default_rng([seed, 5017])``.

    Returns
    -------
    list of dict
        One dict per object with the :data:`CSV_COLUMNS` keys (and
        :data:`SOUP_COLUMN` with a soup level).  ``up_x``,
        ``up_y``, ``up_z`` are the world up direction in file coordinates,
        ``u = R_file_from_canonical @ [0, 0, 1]`` with ``v_file =
        R_file_from_canonical @ v_canonical``; ``height_m`` is the object's
        extent along ``u`` in metres.  Floats are rounded to the 9 decimals
        written to the CSV.
    """
    formats = _check_dataset_args(n, seed, chair_fraction, formats, soup, soup_fraction)
    out_dir = Path(out_dir)
    (out_dir / "meshes").mkdir(parents=True, exist_ok=True)
    kinds = _dataset_kinds(n, chair_fraction, np.random.default_rng(seed))
    id_digits = max(4, len(str(max(n - 1, 0))))
    with_soup = soup != "none"
    soup_of = _soup_choice(kinds, seed, soup, soup_fraction)
    rows: list[dict] = []
    for index, kind in enumerate(kinds):
        ext = formats[index % len(formats)]
        rel_path = f"meshes/s_{index:0{id_digits}d}_{kind}.{ext}"
        row = _write_object(out_dir, rel_path, kind, seed * 100003 + index, soup_of[index], ext)
        if with_soup:
            row[SOUP_COLUMN] = soup_of[index]
        rows.append(row)
    _write_labels(out_dir / "labels.csv", rows, with_soup)
    return rows


def _check_dataset_args(n, seed, chair_fraction, formats, soup, soup_fraction) -> tuple[str, ...]:
    """Raise ValueError on a bad argument of :func:`generate_dataset`; the formats, normalised."""
    if n < 0:
        raise ValueError("n must be non-negative")
    if seed < 0:
        raise ValueError("seed must be non-negative")
    if not 0.0 <= chair_fraction <= 1.0:
        raise ValueError("chair_fraction must be in [0, 1]")
    if not isinstance(soup, str) or soup not in SOUP_LEVELS:
        raise ValueError(f"soup must be one of {SOUP_LEVEL_NAMES}, got {soup!r}")
    if not 0.0 <= soup_fraction <= 1.0:
        raise ValueError("soup_fraction must be in [0, 1]")
    formats = tuple(str(f).lower().lstrip(".") for f in formats)
    if not formats or any(f not in SUPPORTED_FORMATS for f in formats):
        raise ValueError(f"formats must be a non-empty subset of {SUPPORTED_FORMATS}, got {formats}")
    return formats


def _soup_choice(kinds: list[str], seed: int, soup: str, soup_fraction: float) -> list[str]:
    """Each object's soup level: ``soup`` for a ``soup_fraction`` of each label, else "none"."""
    soup_of = ["none"] * len(kinds)
    if soup == "none":
        return soup_of
    # Its own stream: the kinds, shapes and poses stay those of the clean set.
    pick_rng = np.random.default_rng([seed, 5017])
    for label in ("chair", "non_chair"):
        members = [i for i, kind in enumerate(kinds) if KINDS[kind].label == label]
        n_soup = int(np.floor(len(members) * soup_fraction + 0.5))
        for k in pick_rng.permutation(len(members))[:n_soup]:
            soup_of[members[k]] = soup
    return soup_of


def _write_object(out_dir: Path, rel_path: str, kind: str, object_seed: int, soup: str, ext: str) -> dict:
    """Build, rotate and write one object; its labels row (``CSV_COLUMNS`` keys)."""
    # Independent streams for shape and pose, so changing one builder's random draws never
    # changes the rotation of the object.  (spawn(3) begins with the same two children as spawn(2).)
    shape_ss, pose_ss, soup_ss = np.random.SeedSequence(object_seed).spawn(3)
    mesh, info = make_object(kind, np.random.default_rng(shape_ss), soup=soup, soup_rng=np.random.default_rng(soup_ss))
    R_file_from_canonical = Rotation.random(random_state=np.random.default_rng(pose_ss)).as_matrix()
    vertices_file = mesh.vertices @ R_file_from_canonical.T
    mesh_file = trimesh.Trimesh(vertices=vertices_file, faces=mesh.faces, process=False)
    up_file = R_file_from_canonical @ np.array([0.0, 0.0, 1.0])
    (out_dir / rel_path).write_bytes(_export_bytes(mesh_file, ext))
    return {"file": rel_path, "label": info["label"], "seat_kind": info["seat_kind"], "category": info["category"],
            "style": info["style"], "toy": False, "up_x": float(_fmt(up_file[0])), "up_y": float(_fmt(up_file[1])),
            "up_z": float(_fmt(up_file[2])), "height_m": float(_fmt(info["height_m"])), "n_faces": info["n_faces"],
            "seed": object_seed}


def _write_labels(path: Path, rows: list[dict], with_soup: bool) -> None:
    columns = CSV_COLUMNS + ((SOUP_COLUMN,) if with_soup else ())
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow([row["file"], row["label"], row["seat_kind"], row["category"], row["style"],
                             "true" if row["toy"] else "false", _fmt(row["up_x"]), _fmt(row["up_y"]),
                             _fmt(row["up_z"]), _fmt(row["height_m"]), str(row["n_faces"]), str(row["seed"])]
                            + ([row[SOUP_COLUMN]] if with_soup else []))
