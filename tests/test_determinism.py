"""Determinism: the same input gives bit-identical verdicts whatever the rerun, the number of
workers or the order of the objects (timings, memory figures and cache flags aside).

Cheap objects (see tests/test_resume.py): an L-shaped block 20 cm across with 14 cm arms, whose
eight stable poses each run a chunk of sitting trials (V-HACD decomposition, about 5 s with the
ci preset; a thinner post's poses are all skipped as too narrow to sit on), and toy-size
furniture whose poses are all below the sitting window.  Reruns use a fresh decomposition cache, so the decomposition itself is
recomputed and compared too.
"""

from __future__ import annotations

import csv
import json
import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import trimesh

from chair_imagination.synthetic import make_object


def toy(kind: str, seed: int, size_m: float = 0.07) -> trimesh.Trimesh:
    mesh, _ = make_object(kind, np.random.default_rng(seed))
    mesh.apply_scale(size_m / mesh.extents.max())
    return mesh


def l_post(a=0.2, b=0.2, t=0.14, h=0.3) -> trimesh.Trimesh:
    poly = [(0, 0), (a, 0), (a, t), (t, t), (t, b), (0, b)]
    n = len(poly)
    v = [(x, y, 0.0) for x, y in poly] + [(x, y, h) for x, y in poly]
    caps = [(0, 2, 1), (0, 3, 2), (0, 4, 3), (0, 5, 4)]
    f = caps + [(i + n, j + n, k + n) for i, k, j in caps]
    for i in range(n):
        j = (i + 1) % n
        f += [(i, j, j + n), (i, j + n, i + n)]
    return trimesh.Trimesh(v, f, process=False)


def _measured(key: str) -> bool:
    return key in ("timings_s", "time_s") or "rss" in key


def comparable(row: dict) -> dict:
    """Without timings, memory figures and cache flags; ``settings.workers`` is the knob under test."""
    row = {k: v for k, v in json.loads(json.dumps(row)).items() if not _measured(k)}
    for k in ("decomposition_s", "decomposition_cached"):
        (row.get("object") or {}).pop(k, None)
    (row.get("settings") or {}).pop("workers", None)
    return row


def _env(cache: Path) -> dict:
    return {**os.environ, "CHAIR_IMAGINATION_CACHE": str(cache)}


def _classify(path: Path, workers: int, cache: Path) -> dict:
    run = subprocess.run([sys.executable, "-m", "chair_imagination.cli", "classify", str(path), "--json",
                          "--preset", "ci", "--workers", str(workers)],
                         capture_output=True, text=True, timeout=600, env=_env(cache))
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


def test_classify_json_is_identical_across_reruns_and_workers(tmp_path):
    path = tmp_path / "post.obj"
    l_post().export(path)
    one = _classify(path, 1, tmp_path / "cache_a")
    two = _classify(path, 2, tmp_path / "cache_a")           # decomposition from the cache
    again = _classify(path, 2, tmp_path / "cache_b")         # decomposition recomputed
    assert one["settings"]["workers"] == 1 and two["settings"]["workers"] == 2
    assert two["object"]["decomposition_cached"] and not again["object"]["decomposition_cached"]
    assert any(p["n_trials"] > 0 for p in one["stable_poses"]), "the object must run sitting trials"
    assert comparable(one) == comparable(two) == comparable(again)
    # Bit-identical: the JSON text itself, not only the parsed numbers.
    text = [json.dumps(comparable(d), sort_keys=True) for d in (one, two, again)]
    assert text[0] == text[1] == text[2]


OBJECTS = [
    ("meshes/post.off", "non_chair", lambda: l_post()),
    ("meshes/chair.obj", "chair", lambda: toy("four_legged", 0)),
    ("meshes/table.ply", "non_chair", lambda: toy("table", 2)),
    ("meshes/bowl.glb", "non_chair", lambda: toy("bowl", 0)),
    ("meshes/broken.ply", "non_chair", None),
]


def _write_labels(path: Path, objects) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["file", "label", "category", "up_x", "up_y", "up_z"])
        for file, label, _ in objects:
            w.writerow([file, label, Path(file).stem, 0, 0, 1])


def _evaluate(labels: Path, out: Path, workers: int, cache: Path) -> list[str]:
    run = subprocess.run([sys.executable, "-m", "chair_imagination.cli", "evaluate", str(labels), "--out", str(out),
                          "--preset", "ci", "--workers", str(workers)],
                         capture_output=True, text=True, timeout=600, env=_env(cache))
    assert run.returncode == 3, run.stderr  # finished; the broken PLY got no verdict
    return (out / "results.jsonl").read_text().splitlines()


def test_evaluate_lines_are_identical_across_object_order_and_workers(tmp_path):
    data = tmp_path / "data"
    (data / "meshes").mkdir(parents=True)
    for file, _, build in OBJECTS:
        if build is None:
            (data / file).write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n")
        else:
            build().export(data / file)
    _write_labels(data / "labels.csv", OBJECTS)
    shuffled = OBJECTS[:]
    random.Random(3).shuffle(shuffled)
    assert [o[0] for o in shuffled] != [o[0] for o in OBJECTS]
    _write_labels(data / "labels_shuffled.csv", shuffled)  # same folder: same paths in the lines

    first = _evaluate(data / "labels.csv", tmp_path / "run1", 1, tmp_path / "cache1")
    second = _evaluate(data / "labels_shuffled.csv", tmp_path / "run2", 2, tmp_path / "cache2")
    a = {json.loads(line)["file"]: comparable(json.loads(line)) for line in first}
    b = {json.loads(line)["file"]: comparable(json.loads(line)) for line in second}
    assert sorted(a) == sorted(o[0] for o in OBJECTS) and len(first) == len(second) == len(OBJECTS)
    assert a == b
    assert {f: json.dumps(r, sort_keys=True) for f, r in a.items()} == \
           {f: json.dumps(r, sort_keys=True) for f, r in b.items()}
    assert "error" in a["meshes/broken.ply"] and "error" not in a["meshes/post.off"]
    m1 = json.loads((tmp_path / "run1" / "metrics.json").read_text())
    m2 = json.loads((tmp_path / "run2" / "metrics.json").read_text())
    assert _order_free(m1) == _order_free(m2)


def _order_free(metrics: dict) -> dict:
    """Metrics without measurements, their per-object lists sorted (they follow labels.csv's order)."""
    m = {k: v for k, v in json.loads(json.dumps(metrics)).items() if not _measured(k) and k != "run"}
    m["misclassified"] = sorted(m.get("misclassified", []), key=lambda r: r["file"])
    if m.get("pose"):
        m["pose"]["wrong_pose"] = sorted(m["pose"]["wrong_pose"])
    return m


def test_a_turned_object_gets_the_same_verdict_and_functional_pose(tmp_path, monkeypatch):
    """The canonical frame (preprocess.canonical_frame, on in the presets): the same object in
    three orientations gives the same N, S and stable poses, and the same functional pose once
    the turn is undone."""
    from scipy.spatial.transform import Rotation

    from chair_imagination import Settings, imagine

    monkeypatch.setenv("CHAIR_IMAGINATION_CACHE", str(tmp_path / "cache"))
    mesh = l_post()
    s = Settings.preset("ci")
    assert s.preprocess.canonical_frame
    got = []
    for k in range(3):
        R = Rotation.random(random_state=k).as_matrix()
        v = imagine(trimesh.Trimesh(mesh.vertices @ R.T, mesh.faces, process=False), s)
        ups = [R.T @ np.asarray(p.up_in_mesh_frame) for p in v.stable_poses]
        got.append((v.is_chair, v.correct_sittings, v.sitting_quality, [p.correct_sittings for p in v.stable_poses],
                    np.round(ups, 6)))
    for g in got[1:]:
        assert g[:4] == got[0][:4]
        np.testing.assert_allclose(g[4], got[0][4], atol=1e-6)
