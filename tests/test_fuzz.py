"""Issue 7, part 4: hostile input at volume (the seeded fuzz test; the 1,000-case run is benchmarks/fuzz.py).

Real meshes, corrupted by every kind in ``benchmarks/fuzzcases.py`` (byte flips, truncation,
deleted and duplicated lines, NaN and 1e30 coordinates, face indices that name no vertex, a
million-face copy), must each end in a verdict or a clear error.  Each case is first loaded in
this process (``load_mesh``), which is cheap and says which way it must go:

* ``InputError``: the real command line (``python -m chair_imagination.cli classify FILE --json
  --preset ci``, a fresh process) must exit 2 with exactly the same single line on stderr
  (naming the file), no traceback, within ``fuzzcases.TIME_LIMIT_S``;
* it loads: ``prepare`` (ci preset) must give an object or an ``InputError``, and the first few
  loadable cases, and the million-face copy, go through the whole command line to exit 0 or 2.

The dev meshes are optional (skipped with a message where ../shared/data is absent); the
bundled example chair, written in every format, is fuzzed in every checkout.  About 2 minutes
on 2 cores, run one process at a time (most of it is the command line's ~2.5 s of imports).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np
import trimesh

from chair_imagination.io import InputError, load_mesh
from chair_imagination.preprocess import prepare
from chair_imagination.settings import Settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import fuzzcases as fc  # noqa: E402

CI = Settings.preset("ci")
ARGS = ("--json", "--preset", "ci")
BUNDLED = Path(__file__).resolve().parents[1] / "src" / "chair_imagination" / "data" / "example_chair.obj"

#: Loadable cases sent through the whole command line (each costs a full ci classification).
FULL_RUNS = 2


def _one_per_format(dev: Path) -> list[Path]:
    """The first mesh of each format in labels.csv order: fixed, and every loader is exercised."""
    seen: dict[str, Path] = {}
    for row in csv.DictReader((dev / "labels.csv").open()):
        p = dev / row["file"]
        seen.setdefault(p.suffix.lower(), p)
    return [seen[s] for s in sorted(seen)]


def _check_cases(cases: list[fc.FuzzCase], folder: Path, full_runs: int) -> list[str]:
    """Run every case as the module docstring says; return one line per failure."""
    failures, full_left = [], full_runs
    for case in cases:
        path = folder / f"{case.id}{case.suffix}"
        path.write_bytes(case.data)
        where = f"{case.id} ({case.detail})"
        try:
            mesh = load_mesh(path)
            expected = None
        except InputError as exc:
            mesh, expected = None, f"chair-imagination: {exc}"
        if mesh is not None:
            try:
                prepare(mesh, CI.preprocess, name=str(path))
            except InputError as exc:
                expected = f"chair-imagination: {exc}"
            del mesh
            if case.kind != "million_faces":
                if full_left <= 0:
                    path.unlink()
                    continue
                full_left -= 1
        out = fc.run_classify(path, *ARGS)
        bad = fc.problems(out, path)
        if expected is not None and out.code == 2 and out.stderr.strip() != expected:
            bad.append(f"CLI said {out.stderr.strip()!r}, the library {expected!r}")
        if expected is not None and out.code != 2:
            bad.append(f"the library raised InputError, the CLI exited {out.code}")
        if bad:
            failures.append(f"{where}: {'; '.join(bad)}: {out.stderr.strip()[-300:]}")
        path.unlink()
    return failures


def test_fuzzed_dev_meshes(dev_data, tmp_path):
    sources = _one_per_format(dev_data)
    cases = [fc.make_case(kind, src, seed) for kind, src, seed in fc.plan(sources, 21, seed=20261217, n_million=0)]
    # The million-face copy as binary PLY, the quickest format to read (an OBJ copy takes twice as long).
    cases.append(fc.make_case("million_faces", next(s for s in sources if s.suffix == ".ply"), 0))
    assert {c.kind for c in cases} == set(fc.KINDS)
    failures = _check_cases(cases, tmp_path, FULL_RUNS)
    assert not failures, "\n".join(failures)


def test_fuzzed_bundled_chair(tmp_path):
    """The same on the bundled chair, written by trimesh in each of the five formats."""
    chair = trimesh.load(BUNDLED, force="mesh", process=False)
    sources = []
    for ext in ("obj", "off", "stl", "ply", "glb"):
        p = tmp_path / f"chair.{ext}"
        chair.export(p)
        sources.append(p)
    rng = np.random.default_rng(17)
    kinds = [k for k in fc.KINDS if k != "million_faces"]
    cases = []
    for i, kind in enumerate(kinds):
        pool = [s for s in sources if fc.applies(kind, s.suffix)]
        cases.append(fc.make_case(kind, pool[i % len(pool)], int(rng.integers(0, 2**31)), case_id=f"chair-{kind}"))
    failures = _check_cases(cases, tmp_path, full_runs=0)
    assert not failures, "\n".join(failures)


# ---------------------------------------------------------------------- the corruptions themselves
def test_corruptions_are_seeded_and_do_what_they_say():
    """Same seed, same bytes; each kind changes the file the way its name says."""
    src = BUNDLED
    data = src.read_bytes()
    a, b = fc.make_case("byte_flip", src, 3), fc.make_case("byte_flip", src, 3)
    assert a.data == b.data != data and len(a.data) == len(data)
    assert 1 <= sum(x != y for x, y in zip(a.data, data)) <= 8
    cut = fc.make_case("truncate", src, 3).data
    assert 0 < len(cut) < len(data) and data.startswith(cut)
    n_lines = len(data.splitlines())
    assert n_lines - 5 <= len(fc.make_case("delete_lines", src, 3).data.splitlines()) < n_lines
    assert n_lines < len(fc.make_case("duplicate_lines", src, 3).data.splitlines()) <= n_lines + 5
    v0, f0 = fc.load_arrays(data, ".obj")
    for kind, test in (("nan_coord", np.isnan), ("huge_coord", lambda v: np.abs(v) == 1e30)):
        case = fc.make_case(kind, src, 3)
        v, f = fc.load_arrays(case.data, case.suffix)
        assert test(v).any() and np.array_equal(f, f0), kind
    case = fc.make_case("bad_index", src, 4)
    assert case.suffix == ".obj"
    bad = [ln for ln in case.data.decode().splitlines() if ln.startswith("f ")
           and any(not 1 <= abs(int(t.split("/")[0])) <= len(v0) for t in ln.split()[1:])]
    assert 1 <= len(bad) <= 3, case.detail
    v, f = fc.subdivide_to(v0, f0, 10_000)
    assert 10_000 <= len(f) <= 10_003


def test_a_failing_outcome_is_caught(tmp_path):
    """``problems`` itself: a traceback, exit 1, two lines, or a missing file name all fail."""
    path = tmp_path / "x.obj"
    ok = fc.Outcome(2, "", f"chair-imagination: {path}: no faces\n", 1.0, 100.0)
    assert fc.problems(ok, path) == []
    assert fc.problems(fc.Outcome(0, '{"file": 1}\n', "", 1.0, 100.0), path) == []
    assert fc.problems(fc.Outcome(1, "", f"{path}: internal error\n", 1.0, 1.0), path) == ["exit 1"]
    assert "traceback on stderr" in fc.problems(fc.Outcome(2, "", "Traceback (most recent call last):\n", 1, 1), path)
    assert fc.problems(fc.Outcome(2, "", "a\nb\n", 1.0, 1.0), path) == ["2 lines on stderr"]
    assert fc.problems(fc.Outcome(2, "", "no name\n", 1.0, 1.0), path) == ["the stderr line does not name the file"]
    assert fc.problems(fc.Outcome(None, "", "", 121.0, 1.0), path)[0].startswith("killed")
