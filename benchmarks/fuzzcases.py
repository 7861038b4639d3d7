"""Corrupted copies of real meshes, and one run of the command line on each, for fuzzing.

The one place that defines the fuzz corruptions and what counts as a correct outcome; both
``tests/test_fuzz.py`` (a few dozen seeded cases) and ``benchmarks/fuzz.py`` (>= 1,000) use it.

A case is a source mesh file, a corruption ``kind`` and a seed; :func:`make_case` turns it into
the bytes of the corrupted file (same format and extension as the source unless noted).  Kinds:

``byte_flip``        1-8 random bytes XOR-ed with a random non-zero mask, anywhere in the file
``truncate``         the file cut at a uniformly random offset (keeps >= 1 byte)
``delete_lines``     1-5 random lines deleted (text formats: OBJ, OFF)
``duplicate_lines``  1-5 random lines written twice (text formats)
``nan_coord``        coordinates set to NaN: one, a few % or every vertex (re-exported by trimesh)
``huge_coord``       coordinates set to +-1e30 (fits a float32), same choices of vertices
``bad_index``        1-3 face indices replaced by n_vertices + k, -1 - k, 2**31 - 1 or 2**32 - 1
                     (OBJ, OFF, PLY, GLB: STL stores no indices)
``million_faces``    the mesh subdivided to >= 1,000,000 faces, written in its own format

The array-level kinds load the source with trimesh (``process=False``), change the arrays and
write the file again with trimesh in the source's format: the dev meshes were written by trimesh,
so only the corrupted values differ.  When trimesh refuses to write the corrupted arrays in that
format the case is written as OBJ instead (``FuzzCase.suffix`` says which).

:func:`run_classify` runs ``python -m chair_imagination.cli classify FILE`` and measures the
child's wall time and peak RSS with ``os.wait4``; :func:`problems` says what is wrong with an
outcome (empty: it is correct).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

KINDS = ("byte_flip", "truncate", "delete_lines", "duplicate_lines", "nan_coord", "huge_coord", "bad_index",
         "million_faces")
TEXT_SUFFIXES = (".obj", ".off")
INDEXED_SUFFIXES = (".obj", ".off", ".ply", ".glb")
_FILE_TYPE = {".obj": "obj", ".off": "off", ".stl": "stl", ".ply": "ply", ".glb": "glb"}

#: Seconds a single classify run may take before it counts as a hang.
TIME_LIMIT_S = 120.0
MILLION = 1_000_000


def applies(kind: str, suffix: str) -> bool:
    """Whether ``kind`` can corrupt a file of this format."""
    if kind in ("delete_lines", "duplicate_lines"):
        return suffix in TEXT_SUFFIXES
    if kind == "bad_index":
        return suffix in INDEXED_SUFFIXES
    return suffix in _FILE_TYPE


@dataclass(frozen=True)
class FuzzCase:
    """One corrupted file: ``data`` written as ``<id><suffix>``."""

    id: str
    kind: str
    source: Path
    suffix: str
    detail: str
    data: bytes = field(repr=False)


# ---------------------------------------------------------------------- byte- and line-level
def flip_bytes(data: bytes, rng: np.random.Generator) -> tuple[bytes, str]:
    buf = bytearray(data)
    n = int(rng.integers(1, 9))
    offsets = np.sort(rng.integers(0, len(buf), size=n))
    for off in offsets:
        buf[off] ^= int(rng.integers(1, 256))
    return bytes(buf), f"{n} bytes flipped at {offsets.tolist()}"


def truncate(data: bytes, rng: np.random.Generator) -> tuple[bytes, str]:
    cut = int(rng.integers(1, len(data)))
    return data[:cut], f"cut at byte {cut} of {len(data)}"


def _lines(data: bytes) -> list[bytes]:
    return data.splitlines(keepends=True)


def delete_lines(data: bytes, rng: np.random.Generator) -> tuple[bytes, str]:
    lines = _lines(data)
    k = min(int(rng.integers(1, 6)), len(lines) - 1)
    gone = set(rng.choice(len(lines), size=k, replace=False).tolist())
    return b"".join(ln for i, ln in enumerate(lines) if i not in gone), f"deleted lines {sorted(gone)}"


def duplicate_lines(data: bytes, rng: np.random.Generator) -> tuple[bytes, str]:
    lines = _lines(data)
    k = min(int(rng.integers(1, 6)), len(lines))
    twice = set(rng.choice(len(lines), size=k, replace=False).tolist())
    out = []
    for i, ln in enumerate(lines):
        out.append(ln)
        if i in twice:
            # A last line without its line end would merge with its copy: give the copy one.
            out.append(ln if ln.endswith(b"\n") else b"\n" + ln)
    return b"".join(out), f"duplicated lines {sorted(twice)}"


# ---------------------------------------------------------------------- array-level
def load_arrays(data: bytes, suffix: str) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) float64 vertices and (m, 3) int64 faces of a trimesh-readable mesh file's bytes."""
    m = trimesh.load(io.BytesIO(data), file_type=_FILE_TYPE[suffix], force="mesh", process=False)
    return np.array(m.vertices, dtype=np.float64), np.array(m.faces, dtype=np.int64)


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """OBJ bytes for (n, 3) vertices and (m, 3) 0-based faces, written as they are (no checks)."""
    out = io.StringIO()
    np.savetxt(out, vertices, fmt="v %.9g %.9g %.9g")
    np.savetxt(out, faces + 1, fmt="f %d %d %d")
    return out.getvalue().encode()


def write_arrays(vertices: np.ndarray, faces: np.ndarray, suffix: str) -> tuple[bytes, str]:
    """The arrays in ``suffix``'s format as trimesh writes it, or as OBJ where trimesh refuses."""
    try:
        mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
        data = mesh.export(file_type=_FILE_TYPE[suffix])
        return (data.encode() if isinstance(data, str) else bytes(data)), suffix
    except Exception:  # noqa: BLE001 - e.g. an index past the end while writing triangles
        return obj_text(vertices, faces), ".obj"


def _some_vertices(n: int, rng: np.random.Generator) -> tuple[np.ndarray, str]:
    """One vertex, a few percent of them, or all: the three ways a corrupt export goes wrong."""
    how = ("one", "few", "all")[int(rng.integers(0, 3))]
    k = {"one": 1, "few": max(1, n // 30), "all": n}[how]
    return rng.choice(n, size=k, replace=False), how


def set_coordinates(data: bytes, suffix: str, rng: np.random.Generator, value: str) -> tuple[bytes, str, str]:
    """Set one random coordinate of chosen vertices to ``value`` ("nan" or "huge": +-1e30)."""
    v, f = load_arrays(data, suffix)
    rows, how = _some_vertices(len(v), rng)
    cols = rng.integers(0, 3, size=len(rows))
    if value == "nan":
        v[rows, cols] = np.nan
    else:
        v[rows, cols] = 1e30 * rng.choice([-1.0, 1.0], size=len(rows))
    out, suffix = write_arrays(v, f, suffix)
    return out, suffix, f"{value} in {len(rows)} vertices ({how} of {len(v)})"


def bad_indices(data: bytes, suffix: str, rng: np.random.Generator) -> tuple[bytes, str, str]:
    """Replace 1-3 face indices by ones that name no vertex."""
    v, f = load_arrays(data, suffix)
    k = int(rng.integers(1, 4))
    where = rng.integers(0, f.size, size=k)
    choices = [len(v) + int(rng.integers(0, 1000)), -1 - int(rng.integers(0, len(v) + 10)), 2**31 - 1, 2**32 - 1]
    picked = [choices[int(rng.integers(0, len(choices)))] for _ in range(k)]
    flat = f.reshape(-1)
    flat[where] = picked
    out, suffix = write_arrays(v, f, suffix)
    return out, suffix, f"face indices {picked} at {where.tolist()} (mesh has {len(v)} vertices)"


def subdivide_to(vertices: np.ndarray, faces: np.ndarray, min_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Split faces (each into 4, midpoint subdivision) until there are at least ``min_faces``.

    Whole rounds while a round stays at or under ``min_faces``, then only as many faces as needed
    in a last partial round, so the result is just above ``min_faces`` (at most +3).
    """
    v, f = np.asarray(vertices, float), np.asarray(faces, np.int64)
    while len(f) * 4 <= min_faces:
        v, f = trimesh.remesh.subdivide(v, f)
    k = -(-(min_faces - len(f)) // 3)  # each split face adds 3
    if k > 0:
        v, f = trimesh.remesh.subdivide(v, f, face_index=np.arange(k))
    return v, f


def million_faces(data: bytes, suffix: str, n_faces: int = MILLION) -> tuple[bytes, str, str]:
    v, f = load_arrays(data, suffix)
    v2, f2 = subdivide_to(v, f, n_faces)
    out, suffix = write_arrays(v2, f2, suffix)
    return out, suffix, f"{len(f)} faces subdivided to {len(f2)}"


def make_case(kind: str, source: Path, seed: int, case_id: str | None = None) -> FuzzCase:
    """The corrupted file of ``kind`` made from ``source`` with ``np.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    data = Path(source).read_bytes()
    suffix = Path(source).suffix.lower()
    if not applies(kind, suffix):
        raise ValueError(f"{kind} does not apply to {suffix} files")
    if kind == "byte_flip":
        out, detail = flip_bytes(data, rng)
    elif kind == "truncate":
        out, detail = truncate(data, rng)
    elif kind == "delete_lines":
        out, detail = delete_lines(data, rng)
    elif kind == "duplicate_lines":
        out, detail = duplicate_lines(data, rng)
    elif kind == "nan_coord":
        out, suffix, detail = set_coordinates(data, suffix, rng, "nan")
    elif kind == "huge_coord":
        out, suffix, detail = set_coordinates(data, suffix, rng, "huge")
    elif kind == "bad_index":
        out, suffix, detail = bad_indices(data, suffix, rng)
    elif kind == "million_faces":
        out, suffix, detail = million_faces(data, suffix)
    else:
        raise ValueError(f"unknown kind {kind!r}")
    return FuzzCase(case_id or f"{kind}-{seed}-{Path(source).stem}", kind, Path(source), suffix, detail, out)


def plan(sources: list[Path], n: int, seed: int, n_million: int) -> list[tuple[str, Path, int]]:
    """``n`` seeded (kind, source, case seed) triples, kinds in turn, ``n_million`` of them million_faces.

    Each kind draws its sources from those it applies to, so every kind gets about the same
    number of cases; the million-face copies (slow to make and to run) are capped.
    """
    rng = np.random.default_rng(seed)
    kinds = [k for k in KINDS if k != "million_faces"]
    out = []
    for i in range(n - n_million):
        kind = kinds[i % len(kinds)]
        pool = [s for s in sources if applies(kind, s.suffix.lower())]
        out.append((kind, pool[int(rng.integers(0, len(pool)))], int(rng.integers(0, 2**31))))
    for _ in range(n_million):
        out.append(("million_faces", sources[int(rng.integers(0, len(sources)))], int(rng.integers(0, 2**31))))
    return out


# ---------------------------------------------------------------------- running and judging
@dataclass
class Outcome:
    """One classify run: exit code (None: killed at the time limit), output, wall s, peak RSS MB."""

    code: int | None
    stdout: str
    stderr: str
    seconds: float
    peak_rss_mb: float


def classify_command(path: Path, *args: str) -> list[str]:
    return [sys.executable, "-m", "chair_imagination.cli", "classify", str(path), *args]


def run_classify(path: Path, *args: str, timeout: float = TIME_LIMIT_S, env: dict | None = None) -> Outcome:
    """Run the real command line on ``path`` in a fresh process (its own process group).

    Peak RSS is ``ru_maxrss`` of ``os.wait4`` on the child: the largest resident set of the
    child or of any descendant it waited for (Linux reports it in KiB).  At ``timeout`` the
    whole process group is killed and ``code`` is None.
    """
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(classify_command(path, *args), stdout=out, stderr=err, env=env,
                                start_new_session=True)
        killed = threading.Event()

        def kill():
            killed.set()
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)

        watchdog = threading.Timer(timeout, kill)
        watchdog.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            watchdog.cancel()
        seconds = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return Outcome(None if killed.is_set() else proc.returncode, out.read(), err.read(), seconds,
                       usage.ru_maxrss / 1024)


def problems(outcome: Outcome, path: Path, timeout: float = TIME_LIMIT_S, verdict: bool = True) -> list[str]:
    """What is wrong with one ``classify FILE --json`` outcome; an empty list means it is correct.

    Correct: exit 0 with a JSON verdict (unless not ``verdict``: runs that print none), or exit 2 with exactly one line on stderr naming the file and nothing on
    stdout; never a traceback; within ``timeout`` seconds.
    """
    bad = []
    if outcome.code is None:
        return [f"killed after {timeout:.0f} s (a hang)"]
    if "Traceback" in outcome.stderr:
        bad.append("traceback on stderr")
    if outcome.code == 2:
        lines = outcome.stderr.strip().splitlines()
        if len(lines) != 1:
            bad.append(f"{len(lines)} lines on stderr")
        elif str(path) not in lines[0]:
            bad.append("the stderr line does not name the file")
        if outcome.stdout:
            bad.append("output on stdout with exit 2")
    elif outcome.code == 0:
        if verdict and not re.match(r"\s*\{", outcome.stdout):
            bad.append("exit 0 without a JSON verdict")
    else:
        bad.append(f"exit {outcome.code}")
    if outcome.seconds > timeout:
        bad.append(f"{outcome.seconds:.0f} s, above {timeout:.0f} s")
    return bad
