"""Renders of real (coarse) runs: the three files, readable content, best attempt marked."""

import dataclasses
import time
import warnings

import numpy as np
import pytest
from PIL import Image, ImageSequence

from chair_imagination import Settings, imagine
from chair_imagination import render as R
from chair_imagination.render import figures as F
from chair_imagination.pipeline import Imagination, default_example
from chair_imagination.sitting import PoseOutcome
from chair_imagination.synthetic import make_object

# The ci preset with 9 yaws × 1 drop position: the example chair still passes (N = 2, S ≈ 13)
# in a few seconds.  Two workers: the pipeline's trials run in other processes than the re-run.
FAST = Settings.preset("ci").replace(sitting=dict(yaw_count=9, position_count=1), workers=2)


@pytest.fixture(scope="module")
def chair():
    return imagine(default_example(), FAST, keep=True)


@pytest.fixture(scope="module")
def table():
    mesh, _ = make_object("table", np.random.default_rng(0))
    return imagine(mesh, FAST.replace(workers=1), keep=True, name="table")


def _render(im, out):
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        files = R.render_imagination(im, out)
    assert not [w for w in caught if "reproduce" in str(w.message)], [str(w.message) for w in caught]
    return files, time.perf_counter() - t0


def _view(path):
    """The 3D view of functional_pose.png (below the 62-px title band, above the caption)."""
    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    return img, img[62:62 + R.RenderOptions().still_size_px[1]]


def _wood_fraction(rgb):
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return float(np.mean((r > 110) & (r > g) & (g > b) & (r - b > 60)))


def _agent_fraction(rgb):
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return float(np.mean((b > 70) & (b > r + 50) & (b > g + 20)))


def _band_colour(img):
    """Colour of the thin verdict stripe at the top."""
    return tuple(int(x) for x in np.median(img[1:5, :, :].reshape(-1, 3), axis=0))


def test_chair_renders_three_readable_files(chair, tmp_path):
    assert chair.verdict.is_chair, chair.verdict.summary()
    files, seconds = _render(chair, tmp_path / "r")
    assert [f.name for f in files] == ["functional_pose.png", "stable_poses.png", "sitting.gif"]
    assert all(f.exists() and f.stat().st_size > 10_000 for f in files)
    assert seconds < 60

    img, view = _view(files[0])
    W, H = R.RenderOptions().still_size_px
    assert img.shape[1] == W and img.shape[0] > H + 62
    assert len(np.unique(view.reshape(-1, 3), axis=0)) > 500  # shaded, not blank
    assert _wood_fraction(view) > 0.01  # the object is in view ...
    assert _agent_fraction(view) > 0.01  # ... and so is the sitting agent
    assert _band_colour(img) == F._GREEN

    sheet = np.asarray(Image.open(files[1]).convert("RGB")).astype(int)
    tw, th = R.RenderOptions().tile_size_px
    cols = min(4, len(chair.poses))
    assert sheet.shape[1] == cols * tw + (cols - 1) * 4
    assert sheet.shape[0] >= 34 + -(-len(chair.poses) // cols) * (th + 38)
    assert sheet.std() > 20 and _wood_fraction(sheet) > 0.01

    gif = Image.open(files[2])
    frames = [np.asarray(f.convert("RGB")).astype(int) for f in ImageSequence.Iterator(gif)]
    assert files[2].stat().st_size < 1_000_000
    assert len(frames) >= 5
    assert np.abs(frames[0] - frames[-1]).mean() > 1.0  # the agent moved: an animation, not a still
    assert _agent_fraction(frames[-1]) > 0.005


def test_rerun_reproduces_the_pipelines_trial(chair):
    shown = R.choose_trial(chair)
    o = chair.outcomes[chair.verdict.candidate_pose_index]
    assert (shown.pose_index, shown.trial_index) == (chair.verdict.candidate_pose_index, o.best_trial)
    rec = R.record_trial(chair, shown.pose_index, shown.trial_index, every_steps=8)
    stored = o.trials[o.best_trial]
    assert rec.reproduced
    assert rec.trial.steps == stored.steps and np.array_equal(rec.trial.joint_positions, stored.joint_positions)
    assert rec.frames[0].step == 0 and rec.frames[-1].step == stored.steps
    assert all(b.step - a.step <= 8 for a, b in zip(rec.frames, rec.frames[1:]))


def test_non_chair_shows_the_best_attempt(table, tmp_path):
    assert not table.verdict.is_chair
    shown = R.choose_trial(table)
    assert shown is not None and not shown.is_chair
    if table.verdict.candidate_pose_index is None:
        # No correct sitting anywhere: the lowest J·L over every evaluated pose.
        jl = [(sc.J * sc.L, o.index, i) for o in table.outcomes for i, sc in enumerate(o.trial_scores)]
        assert (shown.pose_index, shown.trial_index) == min(jl)[1:]
    files, _ = _render(table, tmp_path / "r")
    assert [f.name for f in files] == ["functional_pose.png", "stable_poses.png", "sitting.gif"]
    img, view = _view(files[0])
    assert _band_colour(img) == F._RED  # "best attempt — not a chair"
    title = img[8:36]
    red = (np.abs(title - np.array(F._RED)).sum(-1) < 60).mean()
    green = (np.abs(title - np.array(F._GREEN)).sum(-1) < 60).mean()
    assert red > 0.01 and green == 0
    assert _wood_fraction(view) > 0.005 and _agent_fraction(view) > 0.005


def test_no_trial_still_renders_the_object(table, tmp_path):
    # Every pose skipped (as for a flat object): no trial to show, no animation.
    outcomes = [PoseOutcome(o.index, "skipped_low", o.top_height_m) for o in table.outcomes]
    verdict = dataclasses.replace(table.verdict, is_chair=False, candidate_pose_index=None, best_trial=None,
                                  sitting_quality=0.0, correct_sittings=0)
    im = Imagination(**{**table.__dict__, "outcomes": outcomes, "verdict": verdict})
    assert R.choose_trial(im) is None
    quick = R.RenderOptions(supersample=1)
    files = R.render_imagination(im, tmp_path / "skipped", quick)
    assert [f.name for f in files] == ["functional_pose.png", "stable_poses.png"]
    img, view = _view(files[0])
    assert _band_colour(img) == F._RED and _wood_fraction(view) > 0.005 and _agent_fraction(view) == 0

    # No stable pose at all.
    im = Imagination(**{**im.__dict__, "poses": [], "outcomes": []})
    files = R.render_imagination(im, tmp_path / "none", quick)
    assert [f.name for f in files] == ["functional_pose.png", "stable_poses.png"]
    assert _wood_fraction(_view(files[0])[1]) > 0.005


def test_rerun_keeps_a_trials_drop_origin(chair):
    # A trial dropped off the OBB centre (the support origin, a seat probe) is re-run from where
    # it was dropped, not from the centre: the recorded re-run matches it bitwise.
    from chair_imagination.sitting import run_trial, trial_world

    k = chair.verdict.candidate_pose_index
    o = chair.outcomes[k]
    spec = dataclasses.replace(o.trials[o.best_trial].spec, origin_xy=(0.05, -0.03))
    world = trial_world(chair.settings)
    try:
        moved = run_trial(world, chair.obj, chair.poses[k], chair.agent, spec, chair.settings)
    finally:
        world.close()
    trials = list(o.trials)
    trials[o.best_trial] = moved
    outcomes = list(chair.outcomes)
    outcomes[k] = dataclasses.replace(o, trials=tuple(trials))
    rec = R.record_trial(dataclasses.replace(chair, outcomes=outcomes), k, o.best_trial)
    assert rec.reproduced and rec.trial.spec.origin_xy == (0.05, -0.03)
    assert np.array_equal(rec.trial.base_position_m, moved.base_position_m)
