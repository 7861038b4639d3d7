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
