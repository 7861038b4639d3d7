"""The three pictures of an imagination (functional pose, stable poses, sitting animation)
and :func:`render_imagination`, which writes them."""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..sitting import TrialSpec, trial_placement
from .replay import ShownTrial, TrialRecording, choose_trial, record_trial
from .scene import RenderOptions, _agent_points, _fit_camera, _floor_tile_m, _object_points, _Scene, _with_floor_patch

if TYPE_CHECKING:
    from ..pipeline import Imagination


# ---------------------------------------------------------------------- text
def _font(size: int, bold: bool = False):
    """DejaVu Sans from matplotlib's data (always installed with it); Pillow's default otherwise."""
    try:
        import matplotlib

        name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
        return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / name), size)
    except Exception:  # noqa: BLE001
        return ImageFont.load_default(size)


def _fit_text(draw: ImageDraw.ImageDraw, text: str, font, width_px: int, keep_end: bool = False) -> str:
    """``text`` shortened with an ellipsis to fit ``width_px``.

    ``keep_end`` cuts from the left instead (the end of a path says most).
    """
    if draw.textlength(text, font=font) <= width_px:
        return text
    while len(text) > 1:
        text = text[1:] if keep_end else text[:-1]
        shown = "…" + text if keep_end else text.rstrip() + "…"
        if draw.textlength(shown, font=font) <= width_px:
            return shown
    return "…"


_GREEN, _RED, _GREY = (30, 120, 50), (180, 40, 40), (90, 90, 90)


def _fmt(x, spec: str = ".3g", none: str = "–") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return none
    return format(x, spec)


# ---------------------------------------------------------------------- the three pictures
def _headline(im, shown: ShownTrial | None, compact: bool = False) -> tuple[str, tuple]:
    """The verdict line and its colour (``compact`` for the small animation)."""
    v = im.verdict
    S, N = v.sitting_quality, v.correct_sittings
    sep = " · " if compact else "  ·  "
    scores = f"S = {S:.3g}{sep}N = {N}"
    if v.is_chair:
        return f"CHAIR{sep}{scores}", _GREEN
    if shown is None:
        return ("not a chair" if compact else f"not a chair — no sitting trial ran{sep}{scores}"), _RED
    return ("best attempt — not a chair" if compact else f"best attempt — not a chair{sep}{scores}"), _RED


def _trial_caption(im, shown: ShownTrial, rec: TrialRecording | None) -> list[str]:
    """Two caption lines: where the trial ran, and what its scores were."""
    o = im.outcomes[shown.pose_index]
    t = o.trials[shown.trial_index]
    sc = o.trial_scores[shown.trial_index]
    here = f" (N = {o.score.N}/{o.score.n_trials} here)" if o.score else ""
    end = {"steps": f"ran all {t.steps} steps", "settled": f"settled after {t.steps} steps",
           "fallen": f"fell to the floor (stopped after {t.steps} steps)",
           "tumbled": f"tumbled far from sitting (stopped after {t.steps} steps)"}.get(t.end, f"{t.end} after {t.steps} steps")
    yaw = f"yaw {math.degrees(t.yaw_rad):.0f}°"
    line1 = (f"stable pose #{shown.pose_index}{here}  ·  {yaw}  ·  "
             f"drop position {t.spec.position_index}  ·  {end}")
    if rec is not None and not rec.reproduced:
        line1 += "  ·  RE-RUN DIFFERS FROM THE PIPELINE"
    head, chest, r_thigh, l_thigh, l_arm, r_arm = (int(x) for x in sc.contacts[:6])
    touching = [f"head {head}" if head else "", f"chest {chest}" if chest else "",
                f"thighs {r_thigh}+{l_thigh}" if r_thigh or l_thigh else "",
                f"arms {l_arm}+{r_arm}" if l_arm or r_arm else ""]
    touching = ", ".join(t for t in touching if t) or "none"
    line2 = (f"{'correct sitting' if sc.correct else 'not a correct sitting'}  ·  J = {sc.J:.3g}  ·  "
             f"L = {sc.L:.3g}  ·  H = {sc.H_m:.2f} m  ·  contact points: {touching}")
    return [line1, line2]


def _banner(img: Image.Image, title: str, colour, subtitle: str, footer: list[str], note: str = "") -> Image.Image:
    """The 3D view with a title band above (``note`` right-aligned) and a caption band below."""
    W, H = img.size
    top, line_h = 62, 17
    bottom = 8 + line_h * len(footer)
    out = Image.new("RGB", (W, H + top + bottom), (255, 255, 255))
    out.paste(img, (0, top))
    d = ImageDraw.Draw(out)
    d.rectangle([0, 0, W, 6], fill=colour)
    f_title, f_sub, f_foot = _font(24, bold=True), _font(13), _font(12)
    d.text((12, 10), _fit_text(d, title, f_title, W - 24), font=f_title, fill=colour)
    note_w = int(d.textlength(note, font=f_sub)) + 24 if note else 0
    d.text((12, 40), _fit_text(d, subtitle, f_sub, W - 24 - note_w, keep_end=True), font=f_sub, fill=_GREY)
    if note:
        d.text((W - note_w + 12, 40), note, font=f_sub, fill=_GREY)
    for i, line in enumerate(footer):
        d.text((12, H + top + 4 + i * line_h), _fit_text(d, line, f_foot, W - 24), font=f_foot, fill=(40, 40, 40))
    return out


def _add_floor_for(scene: _Scene, size_m: float) -> float:
    """Give ``scene`` a floor with tiles scaled to an object of ``size_m``; return the tile size."""
    tile = _floor_tile_m(size_m)
    scene.set_floor(tile)
    return tile


def _render_functional(im, shown: ShownTrial | None, rec: TrialRecording | None, path: Path,
                       opt: RenderOptions) -> None:
    obj = im.obj
    size = float(np.max(obj.extents_m))
    title, colour = _headline(im, shown)
    name = str(getattr(obj, "name", "") or im.verdict.file)
    with _Scene() as scene:
        scene.add_object(obj)
        if rec is not None:
            scene.add_agent(im.agent)
            last = rec.frames[-1]
            scene.set_object(last.object_com_m, last.R_world_obb)
            scene.set_agent(last.link_positions_m, last.R_world_link)
            pts = np.vstack([_object_points(obj, last.object_com_m, last.R_world_obb), _agent_points(im.agent, last)])
            if shown.is_chair:
                scene.add_seat_markers(im.verdict.seats, im.agent.shoulder_width_m)
            kind = "functional pose" if shown.is_chair else "best attempt"
            subtitle = f"{kind}: {name}"
            n = len(im.verdict.seats) if shown.is_chair else 0
            if n:
                subtitle = f"{kind}, {n} seat{'s' if n != 1 else ''} (red: where and which way to sit): {name}"
            footer = _trial_caption(im, shown, rec)
        else:
            # No trial: the object in its first stable pose (or as stored, on the floor).
            if im.poses:
                R, com, _ = trial_placement(obj, im.poses[0], TrialSpec(0, 0, 0), im.settings.sitting)
            else:
                R = np.eye(3)
                V = np.asarray(obj.vertices_obb_m) - obj.com_obb_m
                com = np.array([0.0, 0.0, -V[:, 2].min()])
            scene.set_object(com, R)
            pts = _object_points(obj, com, R)
            subtitle = name
            footer = ["no stable pose found" if not im.poses else "no stable pose was tall enough to sit on"]
        pts = _with_floor_patch(pts, 0.05 * size)
        tile = _add_floor_for(scene, size)
        cam = _fit_camera(pts, opt.still_size_px[0] / opt.still_size_px[1], opt)
        img = scene.render(cam, opt.still_size_px, supersample=opt.supersample)
    _banner(img, title, colour, subtitle, footer, note=f"floor tiles {tile * 100:g} cm").save(path, optimize=True)


def _pose_label(im, k: int, shown: ShownTrial | None) -> tuple[str, str, tuple]:
    """Two label lines and a colour for stable pose ``k``."""
    o = im.outcomes[k] if k < len(im.outcomes) else None
    pose = im.poses[k]
    cand = im.verdict.candidate_pose_index
    line1 = f"#{k}"
    colour = _GREY
    if o is None or o.status != "evaluated" or o.score is None:
        status = {"skipped_low": "skipped (too low)", "pruned": "pruned (cannot win)"}.get(getattr(o, "status", ""),
                                                                              getattr(o, "status", "not run"))
        line1 += f"  {status}"
    else:
        line1 += f"  N = {o.score.N}/{o.score.n_trials}"
        if k == cand:
            line1 += "  candidate"
            colour = _GREEN if im.verdict.is_chair else _RED
        elif shown is not None and k == shown.pose_index:
            line1 += "  best attempt"
            colour = _RED
        elif o.score.N:
            colour = (40, 40, 40)
    H = o.score.H_mean_correct_m if (o is not None and o.score is not None and o.score.N) else None
    drops = f"{pose.n_drops} drop{'s' if pose.n_drops != 1 else ''}"
    H_txt = f"mean H {H:.2f} m" if H is not None else "mean H –"
    line2 = f"{H_txt}  ·  top {o.top_height_m:.2f} m  ·  {drops}" if o else drops
    return line1, line2, colour


def _render_stable_poses(im, shown: ShownTrial | None, path: Path, opt: RenderOptions) -> None:
    obj = im.obj
    size = float(np.max(obj.extents_m))
    tw, th = opt.tile_size_px
    label_h = 38
    n = len(im.poses)
    cols = max(1, min(opt.sheet_columns, n))
    rows = max(1, math.ceil(n / cols))
    title_h, gap = 34, 4
    sheet_w = cols * tw + (cols - 1) * gap
    sheet = Image.new("RGB", (sheet_w, title_h + rows * (th + label_h + gap)), (255, 255, 255))
    d = ImageDraw.Draw(sheet)
    f_title, f1, f2 = _font(15, bold=True), _font(13, bold=True), _font(11)
    cand = im.verdict.candidate_pose_index
    head = f"{n} stable pose{'s' if n != 1 else ''}" + (f"  ·  candidate #{cand}" if cand is not None else "")
    name_w = sheet_w - 16 - int(d.textlength(head + "  ·  ", font=f_title))
    d.text((8, 8), head + "  ·  " + _fit_text(d, str(obj.name), f_title, name_w, keep_end=True), font=f_title,
           fill=(30, 30, 30))
    if n == 0:
        d.text((8, title_h + 8), "no drop came to rest: no stable pose", font=f1, fill=_RED)
        sheet.save(path, optimize=True)
        return
    # Each pose at the yaw of its best correct sitting (so seats face the camera), else yaw 0;
    # one camera for every tile, so heights compare across tiles.
    placements = []
    for k, pose in enumerate(im.poses):
        o = im.outcomes[k] if k < len(im.outcomes) else None
        yaw_index = o.trials[o.best_trial].spec.yaw_index if (o is not None and o.best_trial is not None) else 0
        R, com, _ = trial_placement(obj, pose, TrialSpec(k, yaw_index, 0), im.settings.sitting)
        placements.append((R, com))
    pts = np.vstack([_object_points(obj, com, R, max_points=800) for R, com in placements])
    pts = _with_floor_patch(pts, 0.05 * size)
    with _Scene() as scene:
        scene.add_object(obj)
        _add_floor_for(scene, size)
        cam = _fit_camera(pts, tw / th, opt, margin=0.04)
        # Many poses (fine drop grids): skip the anti-aliasing to keep the time bounded.
        ss = opt.supersample if n <= 12 else 1
        for k, (R, com) in enumerate(placements):
            scene.set_object(com, R)
            img = scene.render(cam, (tw, th), supersample=ss)
            x0, y0 = (k % cols) * (tw + gap), title_h + (k // cols) * (th + label_h + gap)
            sheet.paste(img, (x0, y0))
            line1, line2, colour = _pose_label(im, k, shown)
            if shown is not None and k == shown.pose_index:
                d.rectangle([x0 + 1, y0 + 1, x0 + tw - 2, y0 + th + label_h - 2], outline=colour, width=3)
            d.text((x0 + 8, y0 + th + 3), _fit_text(d, line1, f1, tw - 12), font=f1, fill=colour)
            d.text((x0 + 8, y0 + th + 21), _fit_text(d, line2, f2, tw - 12), font=f2, fill=_GREY)
    sheet.save(path, optimize=True)


def _render_gif(im, shown: ShownTrial, rec: TrialRecording, path: Path, opt: RenderOptions) -> None:
    obj = im.obj
    size = float(np.max(obj.extents_m))
    frames = rec.frames
    # One fixed camera over the whole motion (the drop starts above the object).
    sample = frames[:: max(1, len(frames) // 12)] + [frames[-1]]
    pts = np.vstack([np.vstack([_object_points(obj, f.object_com_m, f.R_world_obb, 500), _agent_points(im.agent, f)])
                     for f in sample])
    pts = _with_floor_patch(pts, 0.03 * size)
    W, H = opt.gif_size_px
    title, colour = _headline(im, shown, compact=True)
    dt_s = im.settings.sitting.time_step_s
    f_title, f_small = _font(14, bold=True), _font(12)
    band = 24
    images = []
    with _Scene() as scene:
        scene.add_object(obj)
        scene.add_agent(im.agent)
        _add_floor_for(scene, size)
        cam = _fit_camera(pts, W / H, opt)
        for f in frames:
            scene.set_object(f.object_com_m, f.R_world_obb)
            scene.set_agent(f.link_positions_m, f.R_world_link)
            view = scene.render(cam, (W, H), supersample=1)
            # The title band sits above the view, not over it (the drop starts at the top edge).
            img = Image.new("RGB", (W, H + band), (255, 255, 255))
            img.paste(view, (0, band))
            d = ImageDraw.Draw(img)
            d.rectangle([0, 0, W, 2], fill=colour)
            d.text((6, 4), _fit_text(d, title, f_title, W - 80), font=f_title, fill=colour)
            d.text((W - 68, 6), f"t {f.step * dt_s:5.2f} s", font=f_small, fill=(40, 40, 40))
            images.append(img)
    _save_gif(images, path, frame_ms=int(round(1000 * dt_s * opt.gif_every_steps)), max_bytes=opt.gif_max_bytes)


def _save_gif(images: list, path: Path, frame_ms: int, max_bytes: int) -> None:
    """An animated GIF with one shared palette, no dithering (small files), thinned to fit."""
    frame_ms = max(20, frame_ms)
    keep = list(images)
    while True:
        # A palette from the first, middle and last frames covers the whole motion's colours.
        ref = [keep[0], keep[len(keep) // 2], keep[-1]]
        W, H = keep[0].size
        mosaic = Image.new("RGB", (W * len(ref), H))
        for i, r in enumerate(ref):
            mosaic.paste(r, (i * W, 0))
        pal = mosaic.quantize(colors=96, method=Image.Quantize.MEDIANCUT)
        q = [f.quantize(palette=pal, dither=Image.Dither.NONE) for f in keep]
        durations = [frame_ms] * len(q)
        durations[0] = 400  # a beat at the drop
        durations[-1] = 2000  # and at rest
        q[0].save(path, save_all=True, append_images=q[1:], duration=durations, loop=0, optimize=False,
                  disposal=1)
        if path.stat().st_size <= max_bytes or len(keep) <= 2:
            return
        keep = keep[:-1:2] + [keep[-1]]
        frame_ms *= 2


# ---------------------------------------------------------------------- entry point
def render_imagination(im: "Imagination", out_dir: str | os.PathLike, options: RenderOptions | None = None) -> list[Path]:
    """Write the renders of one imagination into ``out_dir`` and return their paths.

    Parameters
    ----------
    im : Imagination
        ``imagine(..., keep=True)``'s result.
    out_dir : path-like
        Created if needed.
    options : RenderOptions, optional

    Returns
    -------
    list of Path
        ``functional_pose.png``, ``stable_poses.png`` and, when a trial ran, ``sitting.gif``.
        A trial re-run that does not reproduce the pipeline's record raises a warning (and the
        caption says so); the images still show the re-run.
    """
    opt = options or RenderOptions()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    shown = choose_trial(im)
    rec = None
    if shown is not None:
        rec = record_trial(im, shown.pose_index, shown.trial_index, every_steps=opt.gif_every_steps)
        if not rec.reproduced:
            warnings.warn(f"{im.verdict.file}: re-running trial {shown} did not reproduce the pipeline's "
                          "result; the renders show the re-run", RuntimeWarning, stacklevel=2)
    files = [out / "functional_pose.png", out / "stable_poses.png"]
    _render_functional(im, shown, rec, files[0], opt)
    _render_stable_poses(im, shown, files[1], opt)
    if rec is not None:
        files.append(out / "sitting.gif")
        _render_gif(im, shown, rec, files[2], opt)
    return files
