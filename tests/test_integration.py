"""End to end on generated objects (coarse 'ci' preset for speed; the defaults stay the paper's)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from chair_imagination import Settings, imagine
from chair_imagination.pipeline import default_example
from chair_imagination.synthetic import make_object

CI = Settings.preset("ci").replace(workers=2)


def _example_up():
    for line in default_example().read_text().splitlines()[:5]:
        if "up vector" in line:
            return np.array([float(x) for x in line.split(":")[-1].split()])
    raise AssertionError("example file lost its ground-truth comment")


@pytest.fixture(scope="module")
def chair_verdict():
    return imagine(default_example(), CI)


def test_generated_chair_is_a_chair_with_the_right_up_vector(chair_verdict):
    v = chair_verdict
    assert v.is_chair, v.summary()
    up = np.array(v.functional_pose.up_in_mesh_frame)
    assert 1 - up @ _example_up() <= 0.01  # the paper's criterion
    # The pose maps the mesh onto the floor: its lowest point at z = 0 (within hull tolerance).
    from chair_imagination.io import load_mesh

    m = load_mesh(default_example())
    R = np.array(v.functional_pose.rotation_world_from_mesh)
    t = np.array(v.functional_pose.translation_world_from_mesh_m)
    z = (m.vertices @ R.T + t)[:, 2]
    assert abs(z.min()) < 0.03


@pytest.mark.parametrize("kind, seed", [("table", 3), ("box", 1)])
def test_generated_non_chairs_are_not_chairs(kind, seed):
    mesh, info = make_object(kind, np.random.default_rng(seed))
    v = imagine(mesh, CI, name=kind)
    assert not v.is_chair, v.summary()
    assert v.functional_pose is None


def test_cli_json_is_one_object_and_deterministic(tmp_path):
    """`classify --json` prints exactly one JSON object; reruns agree (timings aside)."""
    settings = tmp_path / "ci.toml"
    settings.write_text(CI.to_toml())
    outs = []
    for _ in range(2):
        run = subprocess.run([sys.executable, "-m", "chair_imagination.cli", "classify", "--json",
                              "--settings", str(settings)], capture_output=True, text=True, timeout=900)
        assert run.returncode == 0, run.stderr
        data = json.loads(run.stdout)
        for key in ("file", "is_chair", "sitting_quality", "correct_sittings", "functional_pose",
                    "stable_poses", "timings_s", "settings", "versions", "seed"):
            assert key in data
        assert set(data["timings_s"]) >= {"preprocess", "stable", "functional", "total"}
        data.pop("timings_s")
        data["object"].pop("decomposition_s")
        data["object"].pop("decomposition_cached")
        outs.append(data)
    assert outs[0] == outs[1]


def test_cli_bad_input_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "broken.ply"
    bad.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n")
    run = subprocess.run([sys.executable, "-m", "chair_imagination.cli", "classify", str(bad)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert run.stdout == ""
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "Traceback" not in run.stderr
