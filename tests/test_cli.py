"""Command-line conventions: ``python -m``, ``--version``, choices and help, the cache command,
and ``imagine()`` on a scene."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import trimesh
import typer

from chair_imagination import __version__, imagine
from chair_imagination.cli import app
from chair_imagination.settings import PRESETS, Settings
from chair_imagination.synthetic import make_object


def _cli(*args, env=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "chair_imagination", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def test_python_dash_m_and_version():
    run = _cli("--version")
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith(f"chair-imagination {__version__} ") and "mujoco" in run.stdout
    run = _cli("--help")
    assert run.returncode == 0 and "classify" in run.stdout and "cache" in run.stdout


def test_an_unknown_preset_is_refused_with_the_choices():
    for command in ("classify", "evaluate", "calibrate"):
        run = _cli(command, "x", "--out", "y", "--preset", "fastest") if command != "classify" else \
            _cli(command, "--preset", "fastest")
        assert run.returncode == 2, (command, run.stderr)
        assert "fastest" in run.stderr and all(p in run.stderr for p in PRESETS), (command, run.stderr)


def test_every_option_of_every_command_has_help():
    group = typer.main.get_command(app)
    options = [(name, p) for name, command in group.commands.items() for p in command.params
               if getattr(p, "param_type_name", "") == "option"]
    assert len(options) > 30
    missing = [f"{name} {p.opts[0]}" for name, p in options if not (p.help or "").strip()]
    assert not missing, missing


def test_cache_command_reports_and_clears_only_its_own_entries(tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()
    mine = ["0123456789abcdef0123456789abcdef.npz", "fedcba9876543210fedcba9876543210-refined.npz", "tmpk2j3.tmp",
            ".0123456789abcdef0123456789abcdef.npz.x1_9.tmp"]
    for name in mine:
        (cache / name).write_bytes(b"x" * 1000)
    (cache / "notes.txt").write_text("a user's file")
    (cache / "0123.npz").write_bytes(b"not a key")
    env = {**os.environ, "CHAIR_IMAGINATION_CACHE": str(cache)}
    run = _cli("cache", env=env)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"{cache}: 4 decompositions, 0.0 MiB"
    run = _cli("cache", "--clear", env=env)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"{cache}: deleted 4 decompositions (0.0 MiB)"
    assert sorted(p.name for p in cache.iterdir()) == ["0123.npz", "notes.txt"]
    run = _cli("cache", env={**os.environ, "CHAIR_IMAGINATION_CACHE": str(tmp_path / "absent")})
    assert run.returncode == 0 and run.stdout.strip().endswith(": 0 decompositions, 0.0 MiB")


def _comparable(verdict) -> dict:
    d = json.loads(verdict.to_json())
    d.pop("timings_s", None)
    d["object"].pop("decomposition_s", None)
    d["object"].pop("decomposition_cached", None)
    d.pop("name", None)
    return d


def test_imagine_accepts_a_scene_as_its_flattened_mesh():
    # A toy-size object: its poses are too low for sitting trials, so this takes a second.
    mesh, _ = make_object("four_legged", np.random.default_rng(0))
    mesh.apply_scale(0.07 / mesh.extents.max())
    a, b = mesh.copy(), mesh.copy()
    a.apply_translation([0.02, 0, 0])
    b.apply_translation([-0.02, 0, 0])
    T = trimesh.transformations.rotation_matrix(0.7, [1, 1, 0], [0.1, 0, 0])
    scene = trimesh.Scene()
    scene.add_geometry(a, transform=T)
    scene.add_geometry(b, transform=T)
    flat = trimesh.util.concatenate([a.copy().apply_transform(T), b.copy().apply_transform(T)])
    s = Settings.preset("ci")
    assert _comparable(imagine(scene, s)) == _comparable(imagine(flat, s))
    try:
        imagine(trimesh.Scene(), s, name="empty.glb")
    except Exception as exc:  # noqa: BLE001
        assert type(exc).__name__ == "InputError" and str(exc) == "empty.glb: the scene holds no geometry"
    else:
        raise AssertionError("an empty scene was accepted")


def test_pose_matrix_and_apply_by_hand():
    from chair_imagination.verdict import Pose

    # A quarter turn about x (file y up -> world z up), then 1 m along x.
    pose = Pose(rotation_world_from_mesh=[[1, 0, 0], [0, 0, -1], [0, 1, 0]], translation_world_from_mesh_m=[1, 0, 0.5],
                up_in_mesh_frame=[0, 1, 0], com_height_m=0.5)
    T = pose.matrix
    assert T.shape == (4, 4) and np.allclose(T @ [0, 2, 0, 1], [1, 0, 2.5, 1])
    box = trimesh.creation.box([0.2, 0.4, 0.6])  # 0.4 m along the file's y
    up = pose.apply(box)
    assert np.allclose(up.bounds, [[0.9, -0.3, 0.0], [1.1, 0.3, 0.4]])  # height 0.4 m, on the floor
    assert np.allclose(pose.apply(box, on_floor=False).bounds[:, 2], [0.3, 0.7])
    assert np.allclose(box.bounds, [[-0.1, -0.2, -0.3], [0.1, 0.2, 0.3]])  # the input is left as it was


def test_export_upright_round_trip_on_the_bundled_chair(tmp_path):
    out = tmp_path / "upright.glb"
    run = _cli("classify", "--preset", "ci", "--json", "--export-upright", str(out), timeout=300)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["is_chair"] and out.is_file()
    mesh = trimesh.load(out, force="mesh")
    assert abs(mesh.bounds[0, 2]) < 1e-6  # on the floor
    tall = mesh.vertices[mesh.vertices[:, 2] > 0.8 * mesh.bounds[1, 2]]
    assert tall[:, 0].mean() < mesh.vertices[:, 0].mean()  # the backrest behind a sitter facing +x
    again = _cli("classify", str(out), "--preset", "ci", "--json", timeout=300)
    up = np.array(json.loads(again.stdout)["functional_pose"]["up_in_mesh_frame"])
    assert 1.0 - up @ [0.0, 0.0, 1.0] <= 0.01, up


def test_export_upright_refuses_other_formats_and_non_chairs(tmp_path):
    run = _cli("classify", "--preset", "ci", "--export-upright", str(tmp_path / "x.off"))
    assert run.returncode == 2 and "--export-upright writes .glb, .obj, .ply, .stl files" in run.stderr
    mesh, _ = make_object("box", np.random.default_rng(0))
    mesh.apply_scale(0.07 / mesh.extents.max())  # toy size: no sitting trials, a second
    mesh.export(tmp_path / "box.ply")
    run = _cli("classify", str(tmp_path / "box.ply"), "--preset", "ci", "--export-upright", str(tmp_path / "up.ply"))
    assert run.returncode == 0 and "not written: not a chair" in run.stderr and not (tmp_path / "up.ply").exists()
