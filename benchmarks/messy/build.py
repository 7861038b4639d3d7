"""Build the "messy" real-mesh evaluation set from its manifests and local repository mirrors.

    python benchmarks/messy/build.py --mirrors /work/.mirror --out benchmarks/data/messy
                                     [--manifests 'benchmarks/messy/manifest-*.csv'] [--only ID,ID]
                                     [--no-checks] [--strict] [--list-repos]

Every row of every ``manifest-*.csv`` beside this script names one object: a file in a public
GitHub repository at a fixed commit (and optionally the scene node(s) to take from it).  The file
is read from the local mirror ``MIRRORS/<owner>+<name>/repo`` (a bare git directory, as the
snapshot fetcher lays it out) with ``git --git-dir ... show COMMIT:PATH``; files it references
(a .gltf's .bin buffers, textures) are read the same way on demand.  It is loaded with trimesh as
one triangle mesh (all scene nodes merged with their transforms, or only the selected ones), put
in the canonical frame (metres, +Z up, on z = 0, bounding box centred in x-y), rotated by a
uniformly random rotation ``R = Rotation.random(random_state=seed)`` (``v_file = R v_canonical``),
and written under ``OUT/meshes/`` in a round-robin of formats (.obj .ply .stl .glb .off).

Outputs: ``OUT/meshes/``, ``OUT/labels.csv`` (the dev set's columns plus ``split`` and
``n_parts``), ``OUT/checks/contact_NN.png`` (side views of every mesh after undoing its rotation)
and ``OUT/README.md`` (counts).  The same manifests and mirrors give byte-identical meshes.

Manifest schema (one header line, then one row per object):
    repo,commit,path,selector,license,label,seat_kind,category,toy,up_axis,rotate_deg,scale,
    target_height_m,split,notes
See benchmarks/messy/README.md.
"""

from __future__ import annotations

import argparse
import csv
import glob
import hashlib
import io
import json
import logging
import math
import os
import posixpath
import subprocess
import sys
import urllib.parse
from collections import Counter, OrderedDict, defaultdict
from fnmatch import fnmatchcase
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FORMATS = [".obj", ".ply", ".stl", ".glb", ".off"]
MANIFEST_COLUMNS = [
    "repo", "commit", "path", "selector", "license", "label", "seat_kind", "category", "toy",
    "up_axis", "rotate_deg", "scale", "target_height_m", "split", "notes",
]
LABEL_COLUMNS = [
    "file", "label", "seat_kind", "category", "toy", "source_repo", "source_path", "commit",
    "license", "up_x", "up_y", "up_z", "height_m", "n_faces", "watertight", "seed", "notes",
    "split", "n_parts",
]
MESH_EXTS = {".obj", ".ply", ".stl", ".glb", ".gltf", ".off", ".dae"}
IMAGE_EXTS = {".png", ".jpg", ".jpeg", ".webp", ".ktx2", ".tga", ".bmp", ".gif", ".tif", ".tiff", ".dds", ".exr", ".hdr"}
SEAT_HEIGHT = 0.45
MAX_RENDER_FACES = 400_000

log = logging.getLogger("messy")


# --------------------------------------------------------------------------- manifests
class ManifestError(ValueError):
    pass


def object_key(row: dict) -> str:
    """The string both the id and the seed are hashed from: "repo:path[:selector]"."""
    key = f"{row['repo']}:{row['path']}"
    if row.get("selector"):
        key += f":{row['selector']}"
    return key


def object_id(row: dict) -> str:
    return "m_" + hashlib.sha1(object_key(row).encode("utf-8")).hexdigest()[:10]


def object_seed(row: dict) -> int:
    return int.from_bytes(hashlib.sha256(object_key(row).encode("utf-8")).digest()[:4], "big")


def read_manifests(pattern: str) -> list[dict]:
    rows: list[dict] = []
    files = sorted(glob.glob(pattern))
    if not files:
        raise ManifestError(f"no manifest matches {pattern}")
    for fn in files:
        with open(fn, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            missing = [c for c in MANIFEST_COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise ManifestError(f"{fn}: missing columns {missing}")
            for lineno, r in enumerate(reader, start=2):
                if not any((v or "").strip() for v in r.values()):
                    continue
                if (r.get("repo") or "").lstrip().startswith("#"):
                    continue  # a commented-out row
                row = {c: (r.get(c) or "").strip() for c in MANIFEST_COLUMNS}
                row["_manifest"] = os.path.basename(fn)
                row["_line"] = lineno
                validate_row(row)
                rows.append(row)
    seen: dict[str, dict] = {}
    for row in rows:
        oid = object_id(row)
        if oid in seen:
            o = seen[oid]
            raise ManifestError(
                f"{row['_manifest']}:{row['_line']} duplicates {o['_manifest']}:{o['_line']} ({object_key(row)})"
            )
        seen[oid] = row
    return rows


def validate_row(row: dict) -> None:
    where = f"{row['_manifest']}:{row['_line']}"
    if row["repo"].count("/") != 1:
        raise ManifestError(f"{where}: repo must be owner/name, got {row['repo']!r}")
    if len(row["commit"]) != 40 or any(c not in "0123456789abcdef" for c in row["commit"].lower()):
        raise ManifestError(f"{where}: commit must be 40 hex digits")
    if row["label"] not in ("chair", "non_chair"):
        raise ManifestError(f"{where}: label must be chair|non_chair")
    if row["seat_kind"] not in ("back", "backless", "none"):
        raise ManifestError(f"{where}: seat_kind must be back|backless|none")
    if row["label"] == "chair" and row["seat_kind"] != "back":
        raise ManifestError(f"{where}: a chair has seat_kind back")
    if row["toy"] not in ("true", "false", ""):
        raise ManifestError(f"{where}: toy must be true|false")
    row["toy"] = row["toy"] or "false"
    if row["split"] not in ("", "tune", "test"):
        raise ManifestError(f"{where}: split must be blank, tune or test")
    up_matrix(row["up_axis"] or "+z")  # raises on a bad axis
    for col in ("rotate_deg", "scale", "target_height_m"):
        if row[col]:
            try:
                v = float(row[col])
            except ValueError:
                raise ManifestError(f"{where}: {col} is not a number: {row[col]!r}") from None
            if col != "rotate_deg" and not v > 0:
                raise ManifestError(f"{where}: {col} must be > 0")
    if not row["category"]:
        raise ManifestError(f"{where}: category is empty")


def assign_splits(rows: list[dict]) -> dict[str, str]:
    """Split by source repository: every object of a repository goes to the same half.

    Repositories with a forced split (any row's `split` column) stay there.  The others start from
    a greedy pass (largest first, ties by SHA-1 of "owner/name"; each to the half whose shortfall is
    larger) and are then improved by single moves and pairwise swaps (in that same order, the best
    improving move each round, until none improves) of the imbalance

        2 x |chairs in test - all chairs / 2| / all chairs + |non-chairs in test - all non-chairs / 2| / all non-chairs,

    so that each half gets about half of each class (and so about half of all objects), the scarcer
    chairs weighing more.  Deterministic: the same manifests give the same split.
    """
    by_repo: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        by_repo[r["repo"]].append(r)
    c_all = sum(r["label"] == "chair" for r in rows) or 1
    n_all = sum(r["label"] != "chair" for r in rows) or 1
    nc = {repo: sum(r["label"] == "chair" for r in rs) for repo, rs in by_repo.items()}
    nn = {repo: sum(r["label"] != "chair" for r in rs) for repo, rs in by_repo.items()}
    out: dict[str, str] = {}
    free = []
    for repo, rs in by_repo.items():
        forced = {r["split"] for r in rs if r["split"]}
        if len(forced) > 1:
            raise ManifestError(f"{repo}: rows force both splits")
        if forced:
            out[repo] = forced.pop()
        else:
            free.append(repo)
    # largest repositories first (they are the hardest to balance), ties by SHA-1 of the name
    free.sort(key=lambda name: (-len(by_repo[name]), hashlib.sha1(name.encode("utf-8")).hexdigest()))

    def totals() -> tuple[int, int]:
        return (sum(nc[r] for r, h in out.items() if h == "test"), sum(nn[r] for r, h in out.items() if h == "test"))

    def cost(ct: int, nt: int) -> float:
        return 2.0 * abs(ct - c_all / 2) / c_all + abs(nt - n_all / 2) / n_all

    for repo in free:  # greedy start
        ct, nt = totals()
        out[repo] = "test" if cost(ct + nc[repo], nt + nn[repo]) <= cost(ct, nt) else "tune"
    for _ in range(10 * len(free) + 10):  # local search: best single move or swap
        ct, nt = totals()
        best, best_cost = None, cost(ct, nt) - 1e-12
        for i, a in enumerate(free):
            sa = 1 if out[a] == "tune" else -1  # +1: a moves into test
            c1 = cost(ct + sa * nc[a], nt + sa * nn[a])
            if c1 < best_cost:
                best, best_cost = (a,), c1
            for b in free[i + 1:]:
                if out[b] == out[a]:
                    continue
                c2 = cost(ct + sa * (nc[a] - nc[b]), nt + sa * (nn[a] - nn[b]))
                if c2 < best_cost:
                    best, best_cost = (a, b), c2
        if best is None:
            break
        for repo in best:
            out[repo] = "test" if out[repo] == "tune" else "tune"
    return out


# --------------------------------------------------------------------------- mirrors
class SourceError(RuntimeError):
    pass


def mirror_git_dir(mirrors: Path, repo: str) -> Path | None:
    base = mirrors / repo.replace("/", "+")
    for cand in (base / "repo" / ".git", base / "repo", base / ".git", base):
        if (cand / "HEAD").is_file() and (cand / "objects").is_dir():
            return cand
    return None


class GitBlobs:
    """Reads files of one commit of a mirror (cached)."""

    def __init__(self, git_dir: Path, commit: str):
        self.git_dir = git_dir
        self.commit = commit
        self._cache: dict[str, bytes] = {}

    def has_commit(self) -> bool:
        p = subprocess.run(
            ["git", "--git-dir", str(self.git_dir), "cat-file", "-e", f"{self.commit}^{{commit}}"],
            capture_output=True,
        )
        return p.returncode == 0

    def read(self, path: str) -> bytes:
        path = posixpath.normpath(path).lstrip("/")
        if path in self._cache:
            return self._cache[path]
        p = subprocess.run(
            ["git", "--git-dir", str(self.git_dir), "show", f"{self.commit}:{path}"],
            capture_output=True,
        )
        if p.returncode != 0:
            msg = p.stderr.decode("utf-8", "replace").strip().splitlines()
            raise SourceError(f"cannot read {path} at {self.commit[:12]}: {msg[-1] if msg else 'git failed'}")
        data = p.stdout
        if data.startswith(b"version https://git-lfs.github.com/spec/v1"):
            raise SourceError(f"{path} is a Git LFS pointer (content absent from the snapshot)")
        self._cache[path] = data
        return data


class GitResolver:
    """A trimesh resolver reading files next to the loaded one from the same commit."""

    def __init__(self, blobs: GitBlobs, base_dir: str):
        self.blobs = blobs
        self.base_dir = base_dir

    def get(self, name: str) -> bytes:
        name = urllib.parse.unquote(str(name)).replace("\\", "/")
        if posixpath.splitext(name)[1].lower() in IMAGE_EXTS:
            # textures are not needed for geometry; the loaders carry on without them
            raise SourceError(f"texture {name!r} not read")
        tried = []
        for cand in (posixpath.join(self.base_dir, name), name, posixpath.join(self.base_dir, posixpath.basename(name))):
            cand = posixpath.normpath(cand)
            if cand in tried or cand.startswith(".."):
                continue
            tried.append(cand)
            try:
                return self.blobs.read(cand)
            except SourceError:
                continue
        raise SourceError(f"referenced file {name!r} not found (tried {tried})")

    # trimesh's resolver interface
    def __getitem__(self, name: str) -> bytes:
        return self.get(name)

    def namespaced(self, namespace: str) -> "GitResolver":
        return GitResolver(self.blobs, posixpath.join(self.base_dir, namespace))

    def write(self, name, data):  # pragma: no cover - never used for loading
        raise NotImplementedError

    def keys(self):  # pragma: no cover
        return []


# --------------------------------------------------------------------------- loading
def up_matrix(up_axis: str) -> np.ndarray:
    """Rotation taking the named source axis, or a direction given as three numbers ("-0.43 -0.01
    0.90": for a model built leaning, the up of the pose it rests in), to +Z (for a direction,
    the smallest such rotation)."""
    parts = up_axis.split()
    if len(parts) == 3:
        try:
            u = np.array([float(v) for v in parts])
        except ValueError:
            raise ManifestError(f"up_axis direction must be three numbers, got {up_axis!r}") from None
        n = float(np.linalg.norm(u))
        if not (np.isfinite(n) and n > 0):
            raise ManifestError(f"up_axis direction must be non-zero and finite, got {up_axis!r}")
        u = u / n
        if np.allclose(u, [0.0, 0.0, -1.0]):
            return up_matrix("-z")  # antiparallel: no smallest rotation; the half turn about x, as named
        from scipy.spatial.transform import Rotation

        return Rotation.align_vectors([[0.0, 0.0, 1.0]], [u])[0].as_matrix()
    table = {
        "+z": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
        "-z": [[1, 0, 0], [0, -1, 0], [0, 0, -1]],
        "+y": [[1, 0, 0], [0, 0, -1], [0, 1, 0]],
        "-y": [[1, 0, 0], [0, 0, 1], [0, -1, 0]],
        "+x": [[0, 0, -1], [0, 1, 0], [1, 0, 0]],
        "-x": [[0, 0, 1], [0, 1, 0], [-1, 0, 0]],
    }
    key = up_axis.strip().lower()
    if key in ("x", "y", "z"):
        key = "+" + key
    if key not in table:
        raise ManifestError(f"up_axis must be one of {sorted(table)} or a direction (three numbers), got {up_axis!r}")
    return np.array(table[key], dtype=float)


def _selected(selector: str, node: str, geom: str) -> bool:
    if not selector:
        return True
    for term in selector.split("|"):
        term = term.strip()
        if term and (fnmatchcase(node, term) or fnmatchcase(geom, term)):
            return True
    return False


def load_source(blobs: GitBlobs, path: str, selector: str = ""):
    """Load one file of a mirror as (vertices float64 (n,3), faces int64 (m,3), info dict)."""
    import trimesh

    data = blobs.read(path)
    inner = path
    if path.lower().endswith((".bz2", ".gz", ".xz")):  # a compressed single mesh (e.g. chair.obj.bz2)
        import bz2
        import gzip
        import lzma

        opener = {".bz2": bz2.decompress, ".gz": gzip.decompress, ".xz": lzma.decompress}
        suffix = posixpath.splitext(path)[1].lower()
        data = opener[suffix](data)
        inner = path[: -len(suffix)]
    elif path.lower().endswith(".zip"):  # an archive holding exactly one mesh file
        import zipfile

        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            members = [n for n in zf.namelist() if posixpath.splitext(n)[1].lower() in MESH_EXTS]
            if len(members) != 1:
                raise SourceError(f"{path}: zip must hold exactly one mesh file, holds {members[:10]}")
            data = zf.read(members[0])
            inner = posixpath.join(posixpath.dirname(path), members[0])
    ext = posixpath.splitext(inner)[1].lower()
    if ext not in MESH_EXTS:
        raise SourceError(f"unsupported file type {ext}")
    if ext in (".gltf", ".glb") and b"KHR_draco_mesh_compression" in data[:2_000_000]:
        try:
            import DracoPy  # noqa: F401
        except ImportError:
            raise SourceError(f"{path} is Draco-compressed (needs the DracoPy package)") from None
    resolver = GitResolver(blobs, posixpath.dirname(inner))
    kwargs: dict = {}
    if ext == ".obj":
        kwargs = {"skip_materials": True}
        if selector:
            kwargs.update(split_objects=True, group_material=False)
    file_type = ext[1:]
    logging.getLogger("trimesh").setLevel(logging.CRITICAL)
    try:
        scene = trimesh.load(
            io.BytesIO(data), file_type=file_type, resolver=resolver, force="scene", process=False, **kwargs
        )
    except SourceError:
        raise
    except Exception as exc:  # the loaders raise many kinds
        raise SourceError(f"trimesh could not load {path}: {type(exc).__name__}: {exc}") from exc

    verts, faces = [], []
    nodes_used = []
    offset = 0
    for node in scene.graph.nodes_geometry:
        transform, gname = scene.graph[node]
        geom = scene.geometry.get(gname)
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        if not _selected(selector, str(node), str(gname)):
            continue
        v = np.asarray(geom.vertices, dtype=np.float64)
        f = np.asarray(geom.faces, dtype=np.int64)
        v = v @ np.asarray(transform[:3, :3], dtype=np.float64).T + np.asarray(transform[:3, 3], dtype=np.float64)
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
        nodes_used.append(str(node))
    if not faces:
        what = f"selector {selector!r} matched no triangle geometry" if selector else "no triangle geometry"
        names = sorted({str(n) for n in scene.graph.nodes_geometry})[:40]
        raise SourceError(f"{path}: {what}; nodes: {names}")
    V = np.concatenate(verts)
    F = np.concatenate(faces)
    # drop faces touching non-finite vertices, then unreferenced vertices (bbox must be the object's)
    bad = ~np.isfinite(V).all(axis=1)
    if bad.any():
        F = F[~bad[F].any(axis=1)]
    used = np.zeros(len(V), dtype=bool)
    used[F.ravel()] = True
    remap = np.cumsum(used) - 1
    V = V[used]
    F = remap[F]
    return V, F, {"nodes": nodes_used, "units": scene.units}


def load_paths(blobs: GitBlobs, paths: str, selector: str = ""):
    """Load one object; `paths` may name several files of the commit separated by "|" (parts of one
    model shipped as separate meshes, merged in their own coordinates)."""
    parts = [p.strip() for p in paths.split("|") if p.strip()]
    Vs, Fs, nodes, off = [], [], [], 0
    for p in parts:
        V, F, info = load_source(blobs, p, selector)
        Vs.append(V)
        Fs.append(F + off)
        off += len(V)
        nodes += info["nodes"]
    return np.concatenate(Vs), np.concatenate(Fs), {"nodes": nodes, "units": info["units"]}


def canonicalize(V: np.ndarray, row: dict) -> tuple[np.ndarray, str]:
    """Source coordinates -> canonical frame (metres, +Z up, on z = 0, centred in x-y)."""
    done = []
    up = row["up_axis"] or "+z"
    M = up_matrix(up)
    if up.lower().lstrip("+") != "z":
        done.append(f"({up}) up -> +Z" if len(up.split()) == 3 else f"{up} up -> +Z")
    deg = float(row["rotate_deg"] or 0.0)
    if deg:
        a = math.radians(deg)
        Rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
        M = Rz @ M
        done.append(f"turned {deg:g} deg about +Z")
    C = V @ M.T
    s = float(row["scale"] or 1.0)
    if s != 1.0:
        C = C * s
        done.append(f"scale x{s:g}")
    if row["target_height_m"]:
        h = float(np.ptp(C[:, 2]))
        t = float(row["target_height_m"])
        if h <= 0:
            raise SourceError("flat object: cannot scale to a height")
        C = C * (t / h)
        done.append(f"scaled to height {t:g} m (x{t / h:.6g})")
    lo, hi = C.min(axis=0), C.max(axis=0)
    C = C - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return C, ", ".join(done) if done else "as stored"


# --------------------------------------------------------------------------- saving
def export_mesh(V: np.ndarray, F: np.ndarray, fmt: str) -> bytes:
    import trimesh

    m = trimesh.Trimesh(vertices=V, faces=F, process=False, validate=False)
    if fmt == ".obj":
        out = trimesh.exchange.obj.export_obj(m, include_normals=False, include_color=False,
                                              include_texture=False, digits=10)
        return out.encode("utf-8")
    if fmt == ".ply":
        return trimesh.exchange.ply.export_ply(m, encoding="binary", vertex_normal=False, include_attributes=False)
    if fmt == ".stl":
        return trimesh.exchange.stl.export_stl(m)
    if fmt == ".off":
        return trimesh.exchange.off.export_off(m, digits=10).encode("utf-8")
    if fmt == ".glb":
        return trimesh.exchange.gltf.export_glb(trimesh.Scene(m), include_normals=False)
    raise ValueError(fmt)


def reload_mesh(path: Path):
    import trimesh

    return trimesh.load(str(path), force="mesh")


def check_roundtrip(V: np.ndarray, F: np.ndarray, loaded, fmt: str) -> None:
    """The saved file, as trimesh loads it, must have the same triangles at the same coordinates."""
    tol = 2e-6 * max(1.0, float(np.abs(V).max()))
    if fmt in (".stl", ".glb"):
        tol = max(tol, 1e-6 * max(1.0, float(np.abs(V).max())) * 8)  # float32 storage
    a = V[F]
    b = np.asarray(loaded.vertices)[np.asarray(loaded.faces)]
    if len(a) != len(b):
        raise SourceError(f"round trip {fmt}: {len(a)} faces written, {len(b)} read")
    if not np.allclose(a, b, atol=tol, rtol=0):
        # loaders may reorder (never seen with trimesh); compare sorted triangle centroids
        ca = np.sort(np.round(a.mean(axis=1) / tol).astype(np.int64), axis=0)
        cb = np.sort(np.round(b.mean(axis=1) / tol).astype(np.int64), axis=0)
        if not np.abs(ca - cb).max() <= 2:
            raise SourceError(f"round trip {fmt}: coordinates differ (max {np.abs(a - b).max():.3g})")


def count_vertex_components(mesh) -> int:
    """Components of faces linked through shared vertices (robust to non-manifold, double-sided shells)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    F = np.asarray(mesh.faces)
    if len(F) == 0:
        return 0
    nv = len(mesh.vertices)
    rows = np.repeat(np.arange(len(F)), 3)
    inc = coo_matrix((np.ones(len(rows)), (rows, F.ravel())), shape=(len(F), nv)).tocsr()
    n, labels = connected_components(inc @ inc.T, directed=False)
    return int(n)


def count_parts(mesh) -> int:
    import trimesh

    if len(mesh.faces) == 0:
        return 0
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    return int(len(np.unique(labels)))


# --------------------------------------------------------------------------- check sheets
def _render_panel(ax, V: np.ndarray, F: np.ndarray, view: str, title: str) -> None:
    from matplotlib.collections import PolyCollection

    if view == "front":  # looking along +Y: x to the right, z up
        h, d = 0, 1
        sign = 1.0
    else:  # looking along -X: y to the right, z up
        h, d = 1, 0
        sign = -1.0
    tri = V[F]
    if len(tri) > MAX_RENDER_FACES:
        idx = np.random.default_rng(0).choice(len(tri), MAX_RENDER_FACES, replace=False)
        tri = tri[np.sort(idx)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nn = np.linalg.norm(n, axis=1)
    nn[nn == 0] = 1
    n = n / nn[:, None]
    light = np.array([0.35, -0.5, 0.8]) if view == "front" else np.array([-0.5, -0.35, 0.8])
    light = light / np.linalg.norm(light)
    shade = 0.35 + 0.6 * np.abs(n @ light)  # two-sided
    depth = sign * tri[:, :, d].mean(axis=1)
    order = np.argsort(-depth)  # far first
    polys = tri[order][:, :, [h, 2]]
    if view != "front":
        polys = polys.copy()
        polys[:, :, 0] *= -1  # keep a right-handed side view
    cols = np.repeat(shade[order][:, None], 3, axis=1) * np.array([0.55, 0.65, 0.85])
    pc = PolyCollection(polys, facecolors=cols, edgecolors="none", linewidths=0, antialiased=False)
    ax.add_collection(pc)
    x0, x1 = polys[:, :, 0].min(), polys[:, :, 0].max()
    z1 = max(V[:, 2].max(), SEAT_HEIGHT)
    pad = 0.05 * max(x1 - x0, z1, 0.2)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(-pad, z1 + pad)
    ax.axhline(0.0, color="red", lw=1.0)
    ax.axhline(SEAT_HEIGHT, color="blue", lw=0.8, ls="--")
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=7)


def write_check_sheets(items: list[dict], out_dir: Path, per_sheet: int = 16, cols: int = 4) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.spatial.transform import Rotation

    out_dir.mkdir(parents=True, exist_ok=True)
    for old in out_dir.glob("contact_*.png"):
        old.unlink()
    written = []
    for s in range(0, len(items), per_sheet):
        chunk = items[s : s + per_sheet]
        rows = math.ceil(len(chunk) / cols)
        fig, axes = plt.subplots(rows, 2 * cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
        for ax in axes.ravel():
            ax.axis("off")
        for i, it in enumerate(chunk):
            mesh = reload_mesh(out_dir.parent / it["file"])
            R = Rotation.random(random_state=it["seed"])
            V = R.inv().apply(np.asarray(mesh.vertices))  # undo the rotation with the stored seed
            F = np.asarray(mesh.faces)
            r, c = divmod(i, cols)
            a1, a2 = axes[r][2 * c], axes[r][2 * c + 1]
            a1.axis("on")
            a2.axis("on")
            t1 = f"{it['id']} {it['label']}{' toy' if it['toy'] == 'true' else ''}"
            t2 = f"{it['category']} {it['seat_kind']} h={it['height_m']:.2f} p={it['n_parts']}"
            _render_panel(a1, V, F, "front", t1)
            _render_panel(a2, V, F, "side", t2)
        fig.tight_layout(pad=0.4)
        fn = out_dir / f"contact_{s // per_sheet:02d}.png"
        fig.savefig(fn, dpi=72)
        plt.close(fig)
        written.append(fn)
    return written


# --------------------------------------------------------------------------- main
def build_one(row: dict, mirrors: Path, out: Path, fmt: str) -> dict:
    from scipy.spatial.transform import Rotation

    git_dir = mirror_git_dir(mirrors, row["repo"])
    if git_dir is None:
        raise SourceError(
            f"no mirror of {row['repo']} under {mirrors} (fetch github:{row['repo']} so that "
            f"{mirrors / row['repo'].replace('/', '+') / 'repo'} is its git directory)"
        )
    blobs = GitBlobs(git_dir, row["commit"])
    if not blobs.has_commit():
        raise SourceError(f"mirror of {row['repo']} lacks commit {row['commit']} (fetch it again)")
    V, F, info = load_paths(blobs, row["path"], row["selector"])
    C, how = canonicalize(V, row)
    seed = object_seed(row)
    R = Rotation.random(random_state=seed)
    Vf = R.apply(C)
    oid = object_id(row)
    rel = f"meshes/{oid}{fmt}"
    data = export_mesh(Vf, F, fmt)
    (out / rel).write_bytes(data)
    loaded = reload_mesh(out / rel)
    check_roundtrip(Vf, F, loaded, fmt)
    up = R.apply([0.0, 0.0, 1.0])
    # topology is measured after welding coincident vertices, so that it does not depend on the
    # format (trimesh's .glb and .stl readers weld differently); the saved file itself is raw
    welded = loaded.copy()
    welded.merge_vertices()
    n_parts = count_parts(welded)
    notes = []
    if row["notes"]:
        notes.append(row["notes"])
    if row["selector"]:
        notes.append(f"selector={row['selector']}")
    notes.append(f"canonical: {how}")
    notes.append(f"components={n_parts}")
    notes.append(f"vertex_components={count_vertex_components(welded)}")
    return {
        "file": rel,
        "label": row["label"],
        "seat_kind": row["seat_kind"],
        "category": row["category"],
        "toy": row["toy"],
        "source_repo": row["repo"],
        "source_path": row["path"],
        "commit": row["commit"],
        "license": row["license"],
        "up_x": f"{up[0]:.9f}",
        "up_y": f"{up[1]:.9f}",
        "up_z": f"{up[2]:.9f}",
        "height_m": f"{float(np.ptp(C[:, 2])):.4f}",
        "n_faces": str(len(loaded.faces)),
        "watertight": "true" if welded.is_watertight else "false",
        "seed": str(seed),
        "notes": "; ".join(notes),
        "split": "",
        "n_parts": str(n_parts),
        "_id": oid,
    }


def write_readme(out: Path, recs: list[dict], failures: list[tuple[dict, str]]) -> None:
    def fmt_counter(c: Counter) -> str:
        return ", ".join(f"{k} {v}" for k, v in sorted(c.items()))

    lines = ["# MESSY evaluation set (chair / non_chair)", ""]
    lines.append("Real public meshes as their sources ship them (many parts, open shells, duplicate faces), built by")
    lines.append("`benchmarks/messy/build.py` from `benchmarks/messy/manifest-*.csv`; see `benchmarks/messy/README.md`.")
    lines.append("Generated: do not edit by hand. Same layout and conventions as the dev set (`meshes/`, `labels.csv`,")
    lines.append("`checks/`), plus the columns `split` (tune | test, by source repository) and `n_parts`.")
    lines.append("")
    lines.append("## Contents")
    lines.append(f"* {len(recs)} meshes: {fmt_counter(Counter(r['label'] for r in recs))}")
    for half in ("tune", "test"):
        hs = [r for r in recs if r["split"] == half]
        lines.append(
            f"* {half}: {len(hs)} meshes ({fmt_counter(Counter(r['label'] for r in hs))}; "
            f"seat_kind {fmt_counter(Counter(r['seat_kind'] for r in hs))}) from "
            f"{len({r['source_repo'] for r in hs})} repositories"
        )
    lines.append(f"* seat_kind: {fmt_counter(Counter(r['seat_kind'] for r in recs))}")
    lines.append(f"* toy: {fmt_counter(Counter(r['toy'] for r in recs))}")
    lines.append(f"* format: {fmt_counter(Counter(Path(r['file']).suffix[1:] for r in recs))}")
    lines.append(f"* watertight (saved file as trimesh loads it, coincident vertices welded): {fmt_counter(Counter(r['watertight'] for r in recs))}")
    parts = np.array([int(r["n_parts"]) for r in recs]) if recs else np.zeros(1)
    lines.append(
        f"* n_parts: min {parts.min()}, median {int(np.median(parts))}, max {parts.max()}; "
        f"1 part: {(parts == 1).sum()}, 2-9: {((parts >= 2) & (parts < 10)).sum()}, "
        f"10-99: {((parts >= 10) & (parts < 100)).sum()}, 100+: {(parts >= 100).sum()}"
    )
    for lab in ("chair", "non_chair"):
        lines.append(f"* {lab} categories: {fmt_counter(Counter(r['category'] for r in recs if r['label'] == lab))}")
    src = Counter(r["source_repo"] for r in recs)
    lines.append("* sources: " + ", ".join(f"{k} {v}" for k, v in src.most_common()))
    if failures:
        lines.append("")
        lines.append(f"## Not built ({len(failures)})")
        for row, msg in failures:
            lines.append(f"* {row['repo']}:{row['path']}{':' + row['selector'] if row['selector'] else ''}: {msg}")
    lines.append("")
    lines.append("## Conventions")
    lines.append("* `up_x, up_y, up_z`: world +Z expressed in the saved file's coordinates (u = R e_z, v_file = R v_canonical,")
    lines.append("  R = scipy `Rotation.random(random_state=seed)`, seed = first 4 bytes big-endian of SHA-256 of")
    lines.append("  \"repo:path[:selector]\"; file name `m_` + 10 hex digits of SHA-1 of the same string).")
    lines.append("* Coordinates are stored raw in every format (a .glb here is NOT glTF Y-up); read with")
    lines.append("  `trimesh.load(path, force='mesh')`. `n_faces` is as that call sees the file; `watertight` and `n_parts`")
    lines.append("  (connected components by shared edges, as `mesh.split` finds them) are measured after `merge_vertices()`, so")
    lines.append("  they do not depend on the format. Double-sided shells (every edge used 4 times) count one part per face;")
    lines.append("  `notes` also gives `vertex_components` (faces linked through shared vertices).")
    lines.append("* `checks/contact_*.png`: each mesh after undoing its rotation, two side views (red: floor, blue dashed: 0.45 m).")
    lines.append("")
    lines.append("## Licenses")
    for lic, n in Counter(r["license"] for r in recs).most_common():
        lines.append(f"* {n} x {lic}")
    (out / "README.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mirrors", default="/work/.mirror", type=Path, help="folder of owner+name/repo git mirrors")
    ap.add_argument("--out", default=Path("benchmarks/data/messy"), type=Path)
    ap.add_argument("--manifests", default=str(HERE / "manifest-*.csv"), help="glob of manifest files")
    ap.add_argument("--only", default="", help="comma-separated ids (m_...) to build (labels.csv then lists only them)")
    ap.add_argument("--no-checks", action="store_true", help="skip the check sheets")
    ap.add_argument("--strict", action="store_true", help="exit non-zero if any object could not be built")
    ap.add_argument("--list-repos", action="store_true",
                    help="print the repositories and commits the manifests need (and whether a mirror has them), then exit")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")

    rows = read_manifests(args.manifests)
    if args.list_repos:
        need = Counter((r["repo"], r["commit"]) for r in rows)
        for (repo, commit), n in sorted(need.items()):
            g = mirror_git_dir(args.mirrors, repo)
            state = "missing" if g is None else ("ok" if GitBlobs(g, commit).has_commit() else "commit absent")
            print(f"{repo} {commit} objects={n} mirror={state}")
        return 0
    splits = assign_splits(rows)  # from the manifests alone: missing mirrors do not move a repository
    for r in rows:
        r["_id"] = object_id(r)
    rows.sort(key=lambda r: r["_id"])
    fmt_of = {r["_id"]: FORMATS[i % len(FORMATS)] for i, r in enumerate(rows)}
    if args.only:
        wanted = {x.strip() for x in args.only.split(",") if x.strip()}
        rows = [r for r in rows if r["_id"] in wanted]

    out: Path = args.out
    (out / "meshes").mkdir(parents=True, exist_ok=True)
    keep = {f"{r['_id']}{fmt_of[r['_id']]}" for r in rows}
    if not args.only:
        for old in (out / "meshes").iterdir():
            if old.name not in keep:
                old.unlink()

    recs, failures = [], []
    missing_repos: dict[str, int] = Counter()
    for i, row in enumerate(rows, 1):
        try:
            rec = build_one(row, args.mirrors, out, fmt_of[row["_id"]])
        except SourceError as exc:
            msg = str(exc)
            if msg.startswith("no mirror of"):
                missing_repos[row["repo"]] += 1
            else:
                log.warning("[%d/%d] %s %s: %s", i, len(rows), row["_id"], object_key(row), msg)
            failures.append((row, msg))
            stale = out / "meshes" / f"{row['_id']}{fmt_of[row['_id']]}"
            if stale.exists():
                stale.unlink()
            continue
        rec["split"] = splits[row["repo"]]
        recs.append(rec)
        log.info("[%d/%d] %s %-10s %-14s faces=%-7s parts=%-5s h=%s %s", i, len(rows), rec["_id"], rec["label"],
                 rec["category"], rec["n_faces"], rec["n_parts"], rec["height_m"], rec["file"])
    for repo, n in sorted(missing_repos.items()):
        log.warning("MISSING MIRROR: %s (%d objects skipped): fetch github:%s into %s", repo, n, repo,
                    args.mirrors / repo.replace("/", "+") / "repo")

    recs.sort(key=lambda r: r["file"])
    with open(out / "labels.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=LABEL_COLUMNS, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in recs:
            w.writerow(r)
    if not args.only:
        write_readme(out, recs, failures)
    if not args.no_checks and recs:
        items = sorted(recs, key=lambda r: (r["label"], r["category"], r["_id"]))
        items = [dict(r, id=r["_id"], height_m=float(r["height_m"]), seed=int(r["seed"])) for r in items]
        sheets = write_check_sheets(items, out / "checks")
        log.info("wrote %d check sheets to %s", len(sheets), out / "checks")
    log.info("built %d of %d objects (%s); %d failed", len(recs), len(rows),
             ", ".join(f"{k} {v}" for k, v in sorted(Counter(r["split"] for r in recs).items())), len(failures))
    return 1 if (failures and args.strict) else 0


if __name__ == "__main__":
    sys.exit(main())
