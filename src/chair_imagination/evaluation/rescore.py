"""Re-decide a finished evaluation under other thresholds, from its stored trials.

Every ``evaluate`` run keeps each trial's raw record (joint angles, link axes, contact counts,
sitting height and the seat measures: ``trials/<id>.npz``).  The correct-sitting test, the
candidate pose, S and the decision are pure functions of those records
(:mod:`chair_imagination.affordance`), so a change of their thresholds can be measured on a whole
run in seconds instead of re-simulating it.  Settings that change the simulation itself (the
body, the drops, the engine, the early stops' own tests) cannot be re-scored:
:func:`simulation_changes` names them.

The re-scoring is exact for a run without the trial-skipping shortcuts (``calibrate``'s runs,
``faithful``).  In a ``fast`` run those shortcuts left some poses and trials unsimulated, chosen
with the run's own thresholds; they stay unsimulated here, so a looser test can only gain where
trials exist (a lower bound of what a new run would find).
"""

from __future__ import annotations

import copy
import zipfile
from pathlib import Path
from typing import Any

from .. import affordance
from ..io import InputError
from ..settings import TRIAL_SKIPPING_SHORTCUTS, Settings
from .calibrate import candidate, object_trials
from .metrics import compute_metrics, pose_correct
from .results import read_results, read_run_settings

__all__ = ["RESCORABLE", "setting_changes", "simulation_changes", "rescore_run"]

#: Settings that only score and decide: re-applying them to stored trials gives what a new run
#: would (up to the trial-skipping shortcuts, see the module docstring).  The rest of
#: ``affordance`` also steers the simulation (the settle test watches the joints that J weighs,
#: the tumble test uses L's weights, the seat measures use their tolerance and depth, the
#: contact margin acts in the engine).
RESCORABLE: dict[str, frozenset[str]] = {
    "affordance": frozenset({"J_thr", "L_thr", "H_min_m", "H_max_m", "P_thr", "contact_rule", "arm_back_height_m",
                             "min_seat_depth_m", "min_back_width_m", "wide_back_m", "min_seat_width_m",
                             "max_seat_hole_radius_m", "max_high_seat_width_m", "high_seat_height_m",
                             "max_seat_hollow_depth_m",
                             "joint_threefold_lo", "joint_threefold_hi"}),
    "decision": frozenset({"candidate_height_mean", "candidate_height_power", "quality", "rule", "S_thr", "N_thr",
                           "s_thr", "min_N_for_S"}),
}
#: Top-level fields that change neither the simulation nor the decision.
_IGNORED = frozenset({"preset", "workers"})


def _flatten(d: dict, prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def setting_changes(base: Settings, variant: Settings) -> dict[str, tuple[Any, Any]]:
    """Dotted setting name -> (base value, variant value) for every setting that differs."""
    a, b = _flatten(base.to_dict()), _flatten(variant.to_dict())
    return {k: (a.get(k), b.get(k)) for k in sorted(set(a) | set(b))
            if a.get(k) != b.get(k) and k.split(".")[0] not in _IGNORED}


def simulation_changes(base: Settings, variant: Settings, changed: dict | None = None) -> list[str]:
    """The dotted names of the settings that differ between ``base`` and ``variant`` and would
    change the simulation (so that stored trials cannot answer for them); ``changed``: their
    :func:`setting_changes`, when already at hand."""
    changed = setting_changes(base, variant) if changed is None else changed
    return [k for k in changed if k.partition(".")[2] not in RESCORABLE.get(k.partition(".")[0], ())]


def _decide(o, s: Settings) -> dict[str, Any]:
    d = s.decision
    cand, N, S = candidate(o, s.affordance, d)
    is_chair = affordance.decide(S, N, d)
    return {"is_chair": bool(is_chair), "correct_sittings": int(N), "sitting_quality": float(S),
            "candidate_pose_index": cand,
            "up_in_mesh_frame": list(o.pose_up[cand]) if cand is not None else None}


def _row(stored: dict, v: dict) -> dict:
    """A result line with the decision fields of ``v`` (what the metrics read)."""
    row = copy.copy(stored)
    row.update(is_chair=v["is_chair"], correct_sittings=v["correct_sittings"],
               sitting_quality=v["sitting_quality"], candidate_pose_index=v["candidate_pose_index"])
    if v["is_chair"]:
        fp = dict(stored.get("functional_pose") or {})
        if stored.get("candidate_pose_index") != v["candidate_pose_index"] or not fp:
            fp = {"up_in_mesh_frame": v["up_in_mesh_frame"]}
        row["functional_pose"] = fp
    else:
        row["functional_pose"] = None
    return row


def rescore_run(run_dir: Path, variant: Settings) -> dict[str, Any]:
    """Re-decide every object of a run folder under ``variant`` and under the run's own settings.

    Returns a JSON-ready dict: ``settings_changed`` (dotted name -> [run's, variant's]),
    ``n_objects``, ``n_rescored`` (objects with stored trials; the others, errors and objects
    without a readable trial file, keep their stored line in both columns), ``run_reproduced`` (how many
    re-scored objects get exactly their stored verdict, N and S under the run's settings),
    ``approximate`` (the run used trial-skipping shortcuts), ``metrics`` (``run`` and ``variant``,
    as :func:`~chair_imagination.evaluation.metrics.compute_metrics`) and ``changes`` (one entry per
    object whose verdict, N or pose differs).

    Raises InputError when the folder holds no run or when ``variant`` changes a setting that
    needs a new simulation.
    """
    run_dir = Path(run_dir)
    base = read_run_settings(run_dir)
    changed = setting_changes(base, variant)
    sim = simulation_changes(base, variant, changed)
    if sim:
        raise InputError(f"{run_dir}: {', '.join(sim)} change{'s' if len(sim) == 1 else ''} the simulation, "
                         "which stored trials cannot answer for: run `evaluate` again with those settings")
    if not (run_dir / "results.jsonl").exists():
        raise InputError(f"{run_dir}: no results.jsonl (is it a folder written by `evaluate`?)")
    rows = [r for r in read_results(run_dir) if r.get("label") in ("chair", "non_chair")]
    rows_run, rows_var, changes = [], [], []
    n_rescored = reproduced = 0
    for r in rows:
        try:
            o = object_trials(run_dir, r)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile):  # a damaged trial file: keep the line
            o = None
        if o is None:
            rows_run.append(r)
            rows_var.append(r)
            continue
        n_rescored += 1
        a, b = _decide(o, base), _decide(o, variant)
        reproduced += (a["is_chair"] == bool(r.get("is_chair")) and a["correct_sittings"] == r.get("correct_sittings")
                       and abs(a["sitting_quality"] - float(r.get("sitting_quality") or 0.0)) <= 1e-9)
        rows_run.append(_row(r, a))
        rows_var.append(_row(r, b))
        if (a["is_chair"], a["correct_sittings"], a["candidate_pose_index"]) != \
                (b["is_chair"], b["correct_sittings"], b["candidate_pose_index"]):
            truth = r.get("up_true")
            changes.append({
                "file": r["file"], "label": r["label"], "category": r.get("category"),
                "is_chair": [a["is_chair"], b["is_chair"]],
                "correct_sittings": [a["correct_sittings"], b["correct_sittings"]],
                "sitting_quality": [a["sitting_quality"], b["sitting_quality"]],
                "candidate_pose_index": [a["candidate_pose_index"], b["candidate_pose_index"]],
                "pose_right": None if truth is None else [
                    bool(a["up_in_mesh_frame"] is not None and pose_correct(a["up_in_mesh_frame"], truth)),
                    bool(b["up_in_mesh_frame"] is not None and pose_correct(b["up_in_mesh_frame"], truth))]})
    skipping = [k for k in TRIAL_SKIPPING_SHORTCUTS if getattr(base.sitting, k, False)]
    return {
        "run": str(run_dir),
        "settings_changed": {k: list(v) for k, v in changed.items()},
        "n_objects": len(rows), "n_rescored": n_rescored, "run_reproduced": reproduced,
        "approximate": bool(skipping), "trial_skipping_shortcuts": skipping,
        "metrics": {"run": compute_metrics(rows_run), "variant": compute_metrics(rows_var)},
        "changes": changes,
    }
