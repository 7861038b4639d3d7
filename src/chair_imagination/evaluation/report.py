"""Plots and a readable summary of an evaluation run (matplotlib, static HTML).

``report.html`` is one self-contained page (inline CSS and JS, no external resources) that opens
from the file system: every link in it is relative to the run folder (plots, renders).
"""

from __future__ import annotations

import html
import json
import math
import os
import posixpath
from pathlib import Path
from urllib.parse import quote

import numpy as np

from .._proc import atomic_write_text, safe_id, to_jsonable
from ..affordance import decide, explain
from ..settings import Settings
from .metrics import pose_error_deg
from .results import read_run_settings

__all__ = ["write_plots", "write_report", "summary_text"]


def write_plots(metrics: dict, out_dir: Path, rows: list[dict] | None = None,
                settings: "Settings | None" = None) -> list[Path]:
    """The report's figures, as PNGs in ``out_dir``.

    ``pr_curve.png``: precision against recall with S as the score, and the verdicts' operating
    point; ``sn_scatter.png`` (with ``rows``): every object's N and S by label and verdict, over
    the region the decision rule of ``settings`` calls chair; ``per_category.png``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    files = []
    pr = metrics.get("pr_curve")
    if pr:
        fig, ax = plt.subplots(figsize=(4.5, 4))
        ax.step(pr["recall"], pr["precision"], where="post", label="S as the score")
        op = metrics.get("operating_point") or {}
        if op.get("precision") is not None and op.get("recall") is not None:
            ax.plot([op["recall"]], [op["precision"]], "o", color="tab:red", label="the verdicts")
        if pr.get("chairs_zero_score"):
            ax.axvline(max(pr["recall"]), color="0.6", lw=0.8, ls=":")
            ax.text(max(pr["recall"]), 0.03, f" {pr['chairs_zero_score']} chairs with S = 0", fontsize=7,
                    color="0.35", ha="right" if max(pr["recall"]) > 0.6 else "left")
        ax.set_xlabel("recall")
        ax.set_ylabel("precision")
        ax.set_xlim(0, 1.02)
        ax.set_ylim(0, 1.02)
        ap = metrics.get("average_precision")
        ax.set_title("chair vs non-chair" + (f", AP = {ap:.3f}" if ap is not None else ""))
        ax.legend(loc="lower left", fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        p = out_dir / "pr_curve.png"
        fig.savefig(p, dpi=100)
        plt.close(fig)
        files.append(p)
    if rows and settings is not None:
        p = _sn_scatter(plt, rows, settings, out_dir / "sn_scatter.png")
        if p is not None:
            files.append(p)
    cats = metrics.get("by_category") or {}
    if cats:
        names = sorted(cats, key=lambda k: (_CATEGORY_ORDER.get(cats[k]["label"], 3), k))
        acc = [cats[k]["accuracy"] for k in names]
        colors = [_CATEGORY_COLOUR.get(cats[k]["label"], "tab:gray") for k in names]
        fig, ax = plt.subplots(figsize=(max(5, 0.22 * len(names) + 1.5), 3.6))
        ax.bar(range(len(names)), acc, color=colors)
        # A category none of whose objects is right still gets a visible mark at 0.
        zeros = [k for k, a in enumerate(acc) if a == 0]
        ax.plot(zeros, [0.0] * len(zeros), "_", color="tab:red", ms=9, mew=3, clip_on=False)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels([f"{k} ({cats[k]['n']})" for k in names], rotation=75, fontsize=7, ha="right")
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("accuracy")
        ax.set_title("accuracy by category (green: chairs, blue: non-chairs, orange: both)", fontsize=9)
        fig.tight_layout()
        p = out_dir / "per_category.png"
        fig.savefig(p, dpi=100)
        plt.close(fig)
        files.append(p)
    return files


_CATEGORY_ORDER = {"chair": 0, "mixed": 1, "non_chair": 2}
_CATEGORY_COLOUR = {"chair": "tab:green", "mixed": "tab:orange", "non_chair": "tab:blue"}


def _sn_scatter(plt, rows: list[dict], settings, path: Path) -> Path | None:
    """N (x) and S (y, symlog) of every object with a verdict, over the rule's chair region."""


    pts = [(int(r.get("correct_sittings") or 0), float(r.get("sitting_quality") or 0.0), r.get("label"),
            bool(r.get("is_chair"))) for r in rows if not r.get("error")]
    if not pts:
        return None
    N = np.array([p[0] for p in pts])
    S = np.array([p[1] for p in pts])
    n_max = max(10, int(N.max()) + 2)
    s_max = max(50.0, float(S.max()) * 1.5)
    fig, ax = plt.subplots(figsize=(5.2, 4))
    gn = np.arange(0, n_max + 1)
    edges = np.concatenate([[0.0], np.geomspace(1e-3, s_max * 1.01, 400)])
    mid = 0.5 * (edges[:-1] + edges[1:])  # each cell takes the rule's answer at its middle
    chair = np.array([[decide(float(sv), int(nv), settings.decision) for nv in gn] for sv in mid], float)
    ax.pcolormesh(np.r_[gn - 0.5, n_max + 0.5], edges, chair, cmap="Greens", vmin=0, vmax=4,
                  shading="flat", rasterized=True)
    # Jitter N a little (seeded): many objects share an N.
    jitter = np.random.default_rng(0).uniform(-0.18, 0.18, len(N))
    for label, colour in (("chair", "tab:green"), ("non_chair", "tab:blue")):
        for called, marker in ((True, "o"), (False, "s")):
            k = [i for i, p in enumerate(pts) if p[2] == label and p[3] == called]
            if not k:
                continue
            wrong = (label == "chair") != called
            ax.scatter(N[k] + jitter[k], S[k], s=22, marker=marker, facecolor=colour if not wrong else "white",
                       edgecolor="tab:red" if wrong else colour, linewidth=1.4 if wrong else 0.5,
                       label=f"{label.replace('_', '-')}, called {'chair' if called else 'non-chair'} ({len(k)})",
                       zorder=3)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlim(-0.7, n_max + 0.5)
    ax.set_ylim(0, s_max)
    ax.set_xlabel("N, correct sittings in the candidate pose")
    ax.set_ylabel("S, sitting quality (m²/rad)")
    ax.set_title("every object; shaded: the rule calls it chair", fontsize=9)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.9)
    ax.grid(alpha=0.25)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def summary_text(metrics: dict) -> str:
    """A few plain lines for the terminal."""
    def f(x, fmt="{:.3f}"):
        return "n/a" if x is None else fmt.format(x)

    pose = metrics.get("pose") or {}
    t = metrics.get("time_s") or {}
    lines = [
        f"objects: {metrics.get('n_objects', 0)} ({_plural(metrics.get('n_chairs', 0), 'chair')}), "
        f"errors: {metrics.get('n_errors', 0)}",
        f"accuracy {f(metrics.get('accuracy'))}  precision {f(metrics.get('precision'))}  "
        f"recall {f(metrics.get('recall'))}  F1 {f(metrics.get('f1'))}  AP {f(metrics.get('average_precision'))}",
        f"functional pose: precision {f(pose.get('precision'))}  recall {f(pose.get('recall'))}  "
        f"(TP {pose.get('true_positives', 0)}, FP {pose.get('false_positives', 0)}, FN {pose.get('false_negatives', 0)})",
        f"time per object: median {f(t.get('median'), '{:.2f}')} s, p90 {f(t.get('p90'), '{:.2f}')} s",
    ]
    oc = pose.get("over_called_chairs") or {}
    if oc.get("n"):
        lines.insert(3, f"functional pose of the {_plural(oc['n'], 'chair')} called chair: {oc['right']} right, "
                        f"median error {oc['median_error_deg']:.1f}°, max {oc['max_error_deg']:.1f}°")
    wrong = [m for m in metrics.get("misclassified", [])]
    if wrong:
        def one(m):
            called = "error" if m.get("error") else ("called chair" if m["is_chair"] else "called non-chair")
            return f"{Path(m['file']).name} ({', '.join(x for x in (m.get('category'), called) if x)})"

        lines.append("misclassified: " + ", ".join(one(m) for m in wrong[:30])
                     + (f" and {len(wrong) - 30} more" if len(wrong) > 30 else ""))
    return "\n".join(lines)


# ---------------------------------------------------------------------- report.html
#: Renders, in the order the detail panel shows them (others follow, by name).
_RENDER_ORDER = ("functional_pose.png", "sitting.gif", "sitting.mp4", "stable_poses.png")
_MEDIA_SUFFIXES = (".png", ".gif", ".jpg", ".jpeg", ".webp", ".mp4", ".webm")
_STATUS_RANK = {"error": 0, "wrong": 1, "ok": 2}


def _render_id(file: str) -> str:
    """Folder name of an object's renders under ``renders/`` (as ``evaluate`` names it)."""
    return safe_id(file)


def _locate(p: Path, out_dir: Path, canonical: Path) -> Path:
    """Where a render listed in a result line is now.

    The run folder's own ``renders/<id>/`` copy wins (it survives moving or copying the whole
    folder); then the path as written (absolute, or relative to the run folder, or to the
    directory the run was started from).
    """
    if (canonical / p.name).exists():
        return canonical / p.name
    if p.is_absolute():
        return p
    if (out_dir / p).exists():
        return out_dir / p
    return Path(os.path.abspath(p))


def _rel_url(f: Path, out_dir: Path) -> str:
    """A URL relative to ``out_dir`` (percent-encoded, forward slashes)."""
    try:
        rel = os.path.relpath(os.path.abspath(f), os.path.abspath(out_dir))
    except ValueError:  # another drive (Windows): no relative path exists
        return Path(os.path.abspath(f)).as_uri()
    return quote(rel.replace(os.sep, posixpath.sep), safe="/")


def _render_files(row: dict, out_dir: Path) -> tuple[list[str], str | None]:
    """Relative URLs of an object's renders, and the render error if rendering failed."""
    listed = row.get("renders")
    canonical = out_dir / "renders" / _render_id(str(row.get("file", "")))
    error = None
    if isinstance(listed, dict):
        error = str(listed.get("error") or listed)
        listed = None
    if isinstance(listed, list):
        files = [_locate(Path(str(p)), out_dir, canonical) for p in listed]
    elif canonical.is_dir():  # rendered, but the line does not list them (e.g. rendered later)
        files = sorted(f for f in canonical.iterdir() if f.suffix.lower() in _MEDIA_SUFFIXES)
    else:
        files = []
    rank = {name: i for i, name in enumerate(_RENDER_ORDER)}
    files.sort(key=lambda f: (rank.get(f.name, len(rank)), f.name))
    return [_rel_url(f, out_dir) for f in files], error


def _verdict_of(r: dict) -> str:
    return "error" if r.get("error") else ("chair" if r.get("is_chair") else "non_chair")


def _status_of(r: dict) -> str:
    v = _verdict_of(r)
    return "error" if v == "error" else ("ok" if v == r.get("label") else "wrong")


def _script_json(obj) -> str:
    """JSON for an inline ``<script type="application/json">``: nothing in it can end the tag."""
    text = json.dumps(to_jsonable(obj), allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _num(x, fmt: str = "{:.3g}") -> tuple[str, str]:
    """(shown text, sort value) of a number that may be missing."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–", ""
    return fmt.format(x), repr(float(x))


def _object_details(r: dict, renders: list[str], render_error: str | None) -> dict:
    """What the detail panel shows for one object."""
    poses = []
    for k, p in enumerate(r.get("stable_poses") or []):
        poses.append({"i": k, "status": p.get("status"), "N": p.get("correct_sittings"),
                      "n": p.get("n_trials"), "H": p.get("mean_sitting_height_m"),
                      "S": p.get("sitting_quality"), "drops": p.get("n_drops"), "top": p.get("top_height_m")})
    fp = r.get("functional_pose") or {}
    return {
        "file": str(r.get("file", "")), "path": r.get("path"), "label": r.get("label"),
        "category": r.get("category"), "verdict": _verdict_of(r), "status": _status_of(r),
        "S": r.get("sitting_quality"), "N": r.get("correct_sittings"),
        "time_s": (r.get("timings_s") or {}).get("total"), "timings": r.get("timings_s"),
        "error": r.get("error"), "error_detail": r.get("error_detail"), "render_error": render_error,
        "renders": renders, "candidate": r.get("candidate_pose_index"), "best_trial": r.get("best_trial"),
        "up": fp.get("up_in_mesh_frame"), "up_true": r.get("up_true"), "pose_error_deg": _pose_error(r),
        "stable_poses": poses,
        "warnings": r.get("warnings") or [],
        "hull_fidelity": (r.get("object") or {}).get("hull_fidelity"),
        "seat_kind": r.get("verdict_seat_kind"), "seat_kind_true": r.get("seat_kind") or None,
        "seats": r.get("seats") or [],
    }


def _metrics_table(metrics: dict) -> str:
    def f(key, fmt="{:.3f}", src=None):
        v = (src if src is not None else metrics).get(key)
        return "–" if v is None else (fmt.format(v) if isinstance(v, (int, float)) else html.escape(str(v)))

    iv = metrics.get("intervals") or {}

    def ci(key):
        lo_hi = iv.get(key)
        return f" <span class='ci'>[{lo_hi[0]:.2f}, {lo_hi[1]:.2f}]</span>" if lo_hi else ""

    pose = metrics.get("pose") or {}
    oc = pose.get("over_called_chairs") or {}
    t = metrics.get("time_s") or {}
    own = "–"
    if oc.get("n"):
        lo_hi = oc.get("interval")
        interval = f" <span class='ci'>[{lo_hi[0]:.2f}, {lo_hi[1]:.2f}]</span>" if lo_hi else ""
        own = (f"{oc['right']} of {oc['n']}" + interval
               + f"; error median {oc['median_error_deg']:.1f}°, max {oc['max_error_deg']:.1f}°")
    items = [
        ("objects", f("n_objects", "{}")),
        ("chairs / non-chairs", f"{f('n_chairs', '{}')} / {f('n_non_chairs', '{}')}"),
        ("errors (no verdict)", f("n_errors", "{}")), ("accuracy", f("accuracy") + ci("accuracy")),
        ("precision", f("precision") + ci("precision")), ("recall", f("recall") + ci("recall")),
        ("F1", f("f1")), ("average precision (S as score)", f("average_precision")),
        ("functional pose precision (paper)", f("precision", src=pose) + ci("pose_precision")),
        ("functional pose recall (paper)", f("recall", src=pose) + ci("pose_recall")),
        ("functional pose right, of the chairs called chair", own),
        ("time per object (median / p90)", f"{f('median', '{:.2f}', t)} / {f('p90', '{:.2f}', t)} s"),
        ("preset / engine", f"{f('settings_preset', '{}')} / {f('engine', '{}')}"),
    ]
    rows = "".join(f"<tr><th scope='row'>{html.escape(k)}</th><td>{v}</td></tr>" for k, v in items)
    note = ("<p class='note'>[low, high]: 95 % Wilson intervals. The paper's pose precision counts every "
            "non-chair called chair as a pose false positive; the row below it scores the pose alone.</p>"
            if iv else "")
    return f"<table class='metrics'>{rows}</table>{note}"


def _run_section(metrics: dict, out_dir: Path) -> str:
    """How the run was made (dataset, times, settings, versions) and links to its files."""
    run = metrics.get("run") or {}
    esc = html.escape
    versions = run.get("versions") or {}
    items = [
        ("dataset", run.get("dataset")), ("command", run.get("command")),
        ("started / finished (UTC)",
         " / ".join(x for x in (run.get("started_utc"), run.get("finished_utc")) if x) or None),
        ("wall time", (f"{run['wall_s']:.0f} s ({run.get('objects_run', 0)} objects run, "
                       f"{run.get('objects_resumed', 0)} from an earlier run)")
         if run.get("wall_s") is not None else None),
        ("preset, engine, seed", ", ".join(str(run[k]) for k in ("preset", "engine", "seed") if k in run) or None),
        ("workers, executor, time limit", f"{run.get('workers')}, {run.get('executor')}, {run.get('timeout_s'):g} s"
         if "workers" in run else None),
        ("versions", ", ".join(f"{k} {v}" for k, v in versions.items() if k != "engine") or None),
    ]
    env = run.get("environment")
    if env:
        items.append(("environment", "as pinned in " + env["constraints"] if env.get("matches") else
                      "differs from " + env["constraints"] + ": " + ", ".join(
                          f"{k} {v.get('installed')} (pinned {v.get('pinned')})" for k, v in env["differs"].items())))
    rows = "".join(f"<tr><th scope='row'>{esc(k)}</th><td>{esc(str(v))}</td></tr>" for k, v in items if v)
    links = " · ".join(f"<a href='{_rel_url(out_dir / n, out_dir)}'>{esc(n)}</a>"
                       for n in ("results.jsonl", "metrics.json", "run.json") if (out_dir / n).exists())
    if not rows and not links:
        return ""
    return (f"<h2>Run</h2><table class='run'>{rows}</table>"
            + (f"<p class='note'>files: {links}</p>" if links else ""))


def _rule_section(settings) -> str:
    """The decision rule written out with the run's thresholds."""
    if settings is None:
        return ""

    items = "".join(f"<li>{html.escape(x)}</li>" for x in explain(settings.affordance, settings.decision))
    return (f"<h2>How an object is called chair</h2><ol class='rule'>{items}</ol>"
            "<p class='note'>Each stable pose gets 54 sitting trials (18 yaws × 3 drop positions); the "
            "objects' S and N are the candidate pose's. The S–N plot below shows every object against this "
            "rule.</p>")


def _run_settings(rows: list[dict], out_dir: Path):
    """The run's Settings: from run.json, else from a result line (None if neither holds them)."""
    try:
        return read_run_settings(out_dir)
    except Exception:  # noqa: BLE001 - no run.json, or an older version's settings: try a result line
        pass
    c = rows[0].get("settings") if rows else None
    if isinstance(c, dict):
        try:
            return Settings.from_record(c)
        except Exception:  # noqa: BLE001 - a report of an older version's settings: no rule shown
            pass
    return None


def _confusion_table(metrics: dict, key: str = "confusion", none_label: str = "non_chair") -> str:
    conf = metrics.get(key) or {}
    m = conf.get("matrix")
    if not m:
        return "<p>no labelled objects</p>"
    labels = conf.get("labels") or ["non_chair", "chair"]
    head = "".join(f"<th scope='col'>called {html.escape(str(l))}</th>" for l in labels)
    body = ""
    for i, l in enumerate(labels):
        cells = "".join(f"<td class='{'diag' if i == j else 'off'}'>{m[i][j]}</td>" for j in range(len(labels)))
        body += f"<tr><th scope='row'>{html.escape(str(l))}</th>{cells}</tr>"
    note = f" (objects that failed count as called {none_label})" if metrics.get("n_errors") else ""
    return (f"<table class='confusion'><tr><th>label \\ verdict</th>{head}</tr>{body}</table>"
            f"<p class='note'>rows: label, columns: verdict{note}</p>")


def _seat_kind_section(metrics: dict) -> str:
    """The seat-kind confusion (``metrics["seat_kind"]``), or nothing for a set without labels."""
    sk = metrics.get("seat_kind")
    if not sk:
        return ""
    sit = sk.get("sittable") or {}
    fmt = lambda v: "–" if v is None else f"{v:.2f}"  # noqa: E731
    return (f"<h3>Seat kind</h3>{_confusion_table(metrics, 'seat_kind', 'none')}"
            f"<p class='note'>{sk['n']} labelled objects, accuracy {sk['accuracy']:.3f}; sittable (back or "
            f"backless) precision {fmt(sit.get('precision'))}, recall {fmt(sit.get('recall'))}. \"backless\": "
            "not a chair by the paper's rule, but a body held upright stays perched on it.</p>")


def _category_table(metrics: dict) -> str:
    cats = metrics.get("by_category") or {}
    if not cats:
        return ""

    def label(v):
        if v.get("label") == "mixed":
            return f"both ({_plural(v.get('n_chairs', 0), 'chair')})"
        return {"chair": "chair", "non_chair": "non-chair"}.get(v.get("label"), str(v.get("label")))

    rows = "".join(
        f"<tr><td>{html.escape(k)}</td><td>{html.escape(label(v))}</td><td>{v.get('n')}</td>"
        f"<td>{v.get('called_chair')}</td><td>{v.get('accuracy', 0):.2f}</td></tr>" for k, v in cats.items())
    return ("<h3>By category</h3><table class='cats'><tr><th>category</th><th>label</th><th>n</th>"
            f"<th>called chair</th><th>accuracy</th></tr>{rows}</table>")


_COLUMNS = (  # (header, sort type or "" for not sortable)
    ("render", ""), ("file", "str"), ("label", "str"), ("category", "str"), ("verdict", "str"),
    ("result", "rank"), ("S", "num"), ("N", "num"), ("seats", "num"), ("pose err °", "num"), ("poses", "num"),
    ("hull fill", "num"),
    ("time s", "num"),
)


def _hull_fill(r: dict):
    """The share of the footprint the collision hulls fill (``object.hull_fidelity``), or None."""
    f = (r.get("object") or {}).get("hull_fidelity") or {}
    return f.get("filled_share")


def _pose_error(r: dict):
    """Degrees between the predicted and the true up vector, for an object with both."""

    if r.get("error"):
        return None
    return pose_error_deg((r.get("functional_pose") or {}).get("up_in_mesh_frame"), r.get("up_true"))


def _object_rows(rows: list[dict], out_dir: Path) -> tuple[str, list[dict]]:
    """The objects table's rows (default order: errors, then misclassified, then right) and details."""
    ordered = sorted(rows, key=lambda r: (_STATUS_RANK[_status_of(r)], str(r.get("file", ""))))
    esc = html.escape
    out, details = [], []
    for i, r in enumerate(ordered):
        renders, render_error = _render_files(r, out_dir)
        details.append(_object_details(r, renders, render_error))
        status = _status_of(r)
        thumb_url = next((u for u in renders if u.rsplit("/", 1)[-1] == "functional_pose.png"),
                         next((u for u in renders if u.lower().endswith((".png", ".gif", ".jpg"))), None))
        # Eager thumbnails for the first rows; lazy beyond, so large runs open quickly.
        lazy = " loading='lazy'" if i >= 100 else ""
        thumb = (f"<img class='thumb' src='{esc(thumb_url)}' alt='render of {esc(str(r.get('file', '')))}'{lazy}>"
                 if thumb_url else "<span class='none'>–</span>")
        S_txt, S_v = _num(r.get("sitting_quality") if not r.get("error") else None)
        N_txt, N_v = _num(r.get("correct_sittings") if not r.get("error") else None, "{}")
        P_txt, P_v = _num(len(r["stable_poses"]) if isinstance(r.get("stable_poses"), list) else None, "{}")
        T_txt, T_v = _num((r.get("timings_s") or {}).get("total"), "{:.1f}")
        F_txt, F_v = _num(_hull_fill(r), "{:.0%}")
        E_txt, E_v = _num(_pose_error(r), "{:.1f}")
        seat_list = r.get("seats") if not r.get("error") else None
        kind = r.get("verdict_seat_kind")
        Z_v = str(len(seat_list)) if isinstance(seat_list, list) else ""
        Z_txt = (f"{len(seat_list)} {esc(kind)}" if seat_list else esc(kind) if kind == "none" else "–")
        file = str(r.get("file", ""))
        cells = [
            ("", thumb),
            (file.lower(), f"<span class='file' title='{esc(str(r.get('path') or file))}'>{esc(file)}</span>"
             + (f"<div class='errmsg'>{esc(str(r['error']))}</div>" if r.get("error") else "")),
            (str(r.get("label", "")), esc(str(r.get("label", "")))),
            (str(r.get("category", "")), esc(str(r.get("category", "")))),
            (_verdict_of(r), esc(_verdict_of(r))),
            (str(_STATUS_RANK[status]), f"<span class='badge {status}'>{status}</span>"),
            (S_v, S_txt), (N_v, N_txt), (Z_v, Z_txt), (E_v, E_txt), (P_v, P_txt), (F_v, F_txt), (T_v, T_txt),
        ]
        tds = "".join(f"<td data-v='{esc(v)}'>{c}</td>" for v, c in cells)
        out.append(f"<tr class='st-{status}' data-i='{i}' tabindex='0'>{tds}</tr>")
    return "\n".join(out), details



def _asset(name: str) -> str:
    """A file of ``evaluation/assets`` (the page's CSS and JS, inlined so the page stands alone)."""
    from importlib.resources import files

    return files(__package__).joinpath("assets", name).read_text(encoding="utf-8")



def write_report(rows: list[dict], metrics: dict, out_dir: Path, settings: "Settings | None" = None) -> Path:
    """Write ``out_dir/report.html`` (and the plots it shows) and return its path.

    The page holds the metrics, the PR curve and per-category plots, the confusion table and
    one row per object (thumbnail of its functional-pose render, label, verdict, S, N, time),
    errors and misclassified objects first.  Column headers sort; a row opens a panel with all
    of the object's renders and its stable poses; ``report.html#obj=<file>`` opens one directly.
    It uses no external resources and only links relative to ``out_dir``, so the folder can be
    moved or opened from the file system as it is.

    Parameters
    ----------
    rows : list of dict
        Result lines (``results.jsonl``), possibly with ``renders`` (paths, or ``{"error": ...}``).
    metrics : dict
        ``compute_metrics(rows)`` (plus ``settings_preset`` and ``engine``).
    out_dir : path-like
        The run folder.
    settings : Settings, optional
        The run's settings, whose decision rule the page writes out.  Default: read back from
        ``run.json`` or a result line (a report rebuilt from a run folder).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    settings = settings or _run_settings(rows, out_dir)
    plots = write_plots(metrics, out_dir, rows, settings)
    esc = html.escape
    body_rows, details = _object_rows(rows, out_dir)
    n_err = sum(1 for d in details if d["status"] == "error")
    n_wrong = sum(1 for d in details if d["status"] == "wrong")
    heads = "".join(f"<th scope='col'{f' data-type={chr(39)}{t}{chr(39)}' if t else ''}>{esc(h)}</th>"
                    for h, t in _COLUMNS)
    plot_imgs = "".join(f"<img src='{_rel_url(p, out_dir)}' alt='{esc(p.stem)}'>" for p in plots)
    metrics_small = {k: v for k, v in metrics.items() if k != "pr_curve"}
    doc = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>chair-imagination report</title>
<style>{_asset("report.css")}</style></head>
<body>
<h1>chair-imagination evaluation</h1>
<div id="notice" role="alert"></div>
<div class="top">
<div><h2>Metrics</h2>{_metrics_table(metrics)}</div>
<div><h2>Confusion</h2>{_confusion_table(metrics)}{_seat_kind_section(metrics)}<div class="cats-box">{_category_table(metrics)}</div></div>
</div>
{_rule_section(settings)}
<div class="plots">{plot_imgs}</div>
{_run_section(metrics, out_dir)}
<details><summary>summary text</summary><pre>{esc(summary_text(metrics))}</pre></details>
<h2>Objects</h2>
<p class="note">{len(details)} objects: {n_err} failed, {n_wrong} misclassified (listed first).
Click a column header to sort, a row to see its renders.</p>
<div class="wrap">
<div id="objects-box"><table id="objects"><thead><tr>{heads}</tr></thead>
<tbody>
{body_rows}
</tbody></table></div>
<aside id="detail" hidden></aside>
</div>
<script type="application/json" id="objects-data">{_script_json(details)}</script>
<script type="application/json" id="metrics">{_script_json(metrics_small)}</script>
<script>{_asset("report.js")}</script>
</body></html>
"""
    return atomic_write_text(out_dir / "report.html", doc)
