"""What an evaluation run got wrong, and which test of the sitting model each miss fails.

    python benchmarks/misses.py benchmarks/runs/<run> [more runs] [--json out.json]

For every object of a run that is wrong in verdict or in functional pose it prints the label,
the verdict, N and S of the candidate, the candidate's angle to the labelled up, and, for the
stable pose nearest the labelled up (the one a chair should be found in), its status, its N and
the *single-test gains*: for each test of the correct-sitting rule, how many of that pose's
stored trials would become correct sittings if that test alone were dropped.  A test with gains
is the one that stands between a trial and a sitting; no gains anywhere means that every
near trial fails two tests or more (or that the body never sat).

It reads the run's stored trials (``trials/<id>.npz``) under the run's own settings, so it
simulates nothing.  On a ``fast`` run a pose the futility stop abandoned has only its first
trials stored, so its gains are a lower bound.  Per the held-out rule, do not run it on a set
you report as a test.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from chair_imagination.agent import link_reference_axes
from chair_imagination.evaluation.calibrate import _trial_arrays, correct_trials, object_trials
from chair_imagination.evaluation.metrics import pose_correct, pose_error_deg
from chair_imagination.evaluation.results import read_results, read_run_settings
from chair_imagination.settings import AffordanceSettings

#: Each test of ``affordance.correct_sittings`` and the settings that turn it off alone.
RELAXED: dict[str, dict] = {
    "J": dict(J_thr=np.inf),
    "L": dict(L_thr=np.inf),
    "H": dict(H_min_m=0.0, H_max_m=np.inf),  # H is 0 without thigh contacts, which "contacts" needs
    "contacts": dict(P_thr=0, contact_rule="reference"),  # both thighs still have to touch
    "seat_depth": dict(min_seat_depth_m=0.0),
    "back_width": dict(min_back_width_m=0.0),
    "high_seat_width": dict(max_high_seat_width_m=0.0),
    "seat_hole": dict(max_seat_hole_radius_m=0.0),
    "seat_hollow": dict(max_seat_hollow_depth_m=0.0),
}


def single_test_gains(o, a: AffordanceSettings, pose: int) -> tuple[int, int, dict[str, int]]:
    """(trials, correct sittings, gains) of stable pose ``pose`` of object ``o``
    (:class:`~chair_imagination.evaluation.calibrate.ObjectTrials`) under ``a``; ``gains[test]``
    counts the pose's trials that are not correct sittings and would be with ``test`` dropped
    (``RELAXED``)."""
    arrays = _trial_arrays(o, a, link_reference_axes(a.link_reference))
    in_pose = np.asarray(o.pose_index) == pose
    base = correct_trials(o, a, arrays)
    gains = {name: int((correct_trials(o, dataclasses.replace(a, **kw), arrays) & ~base & in_pose).sum())
             for name, kw in RELAXED.items()}
    return int(in_pose.sum()), int((base & in_pose).sum()), gains


def nearest_pose(pose_up: list, up_true) -> tuple[int, float]:
    """(index, angle in degrees) of the stable pose whose up (mesh frame) is nearest ``up_true``."""
    angles = [pose_error_deg(p, up_true) for p in pose_up]
    k = int(np.argmin(angles))
    return k, angles[k]


def misses(run_dir: Path) -> list[dict]:
    """One record per object of ``run_dir`` that is wrong in verdict or functional pose."""
    a = read_run_settings(run_dir).affordance
    out = []
    for row in read_results(run_dir):
        if row.get("error") or row.get("label") not in ("chair", "non_chair"):
            continue
        is_chair, chair = bool(row["is_chair"]), row["label"] == "chair"
        poses = row.get("stable_poses") or []
        up = row.get("up_true")
        cand = row.get("candidate_pose_index")
        pose_ok = (cand is not None and up is not None and pose_correct(poses[cand]["up_in_mesh_frame"], up))
        if is_chair == chair and (not chair or pose_ok or up is None):
            continue
        rec = dict(run=run_dir.name, file=row["file"], label=row["label"], category=row.get("category", ""),
                   is_chair=is_chair, N=row["correct_sittings"], S=round(float(row["sitting_quality"]), 2),
                   candidate_deg=None, upright=None)
        if up is not None and poses:
            k, ang = nearest_pose([p["up_in_mesh_frame"] for p in poses], up)
            if cand is not None:
                rec["candidate_deg"] = round(pose_error_deg(poses[cand]["up_in_mesh_frame"], up), 1)
            o = object_trials(run_dir, row)
            upright = dict(pose=k, deg=round(ang, 1), status=poses[k].get("status"))
            if o is not None:
                n, N, gains = single_test_gains(o, a, k)
                upright.update(trials=n, N=N, gains={t: g for t, g in gains.items() if g})
            rec["upright"] = upright
        out.append(rec)
    return out


def _line(m: dict) -> str:
    verdict = "chair" if m["is_chair"] else "not a chair"
    s = (f"{Path(m['file']).name:22s} {m['label']:9s} {m['category'][:14]:14s} called {verdict:11s} "
         f"N={m['N']:<3d} S={m['S']:<6g}")
    if m["candidate_deg"] is not None:
        s += f" candidate {m['candidate_deg']:g}° off"
    u = m["upright"]
    if u:
        s += f" | upright pose {u['pose']} ({u['deg']:g}°, {u['status']})"
        if "N" in u:
            gains = ", ".join(f"{t} +{g}" for t, g in u["gains"].items()) or "none"
            s += f": N={u['N']} of {u['trials']}, single-test gains: {gains}"
    return s


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="run folders (benchmarks/runs/...)")
    p.add_argument("--json", type=Path, help="also write the records here")
    args = p.parse_args(argv)
    found, tally = [], Counter()
    for run in args.runs:
        if not (run / "results.jsonl").exists():
            print(f"{run}: no results.jsonl (not a run folder)", file=sys.stderr)
            return 2
        ms = misses(run)
        n = sum(1 for _ in read_results(run))
        print(f"== {run.name}: {len(ms)} wrong of {n}")
        for m in ms:
            print("  " + _line(m))
            if m["label"] == "chair" and m["upright"] and m["upright"].get("gains"):
                tally.update(m["upright"]["gains"].keys())
        found += ms
    if tally:
        print("chairs missed or misplaced, by the tests that alone keep trials of their upright pose from "
              "sitting: " + ", ".join(f"{t} {c}" for t, c in tally.most_common()))
    if args.json:
        args.json.write_text(json.dumps(found, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
