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

__all__ = ["write_plots", "write_report", "summary_text"]


def write_plots(metrics: dict, out_dir: Path) -> list[Path]:
    """PR curve (sitting quality as the score) and per-category accuracy, as PNGs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    files = []
    pr = metrics.get("pr_curve")
    if pr:
        fig, ax = plt.subplots(figsize=(4.5, 4))
        ax.step(pr["recall"], pr["precision"], where="post")
        ax.set_xlabel("recall")
        ax.set_ylabel("precision")
        ax.set_xlim(0, 1.02)
        ax.set_ylim(0, 1.02)
        ax.set_title(f"chair vs non-chair, AP = {metrics.get('average_precision', 0):.3f}")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        p = out_dir / "pr_curve.png"
        fig.savefig(p, dpi=100)
        plt.close(fig)
        files.append(p)
    cats = metrics.get("by_category") or {}
    if cats:
        names = sorted(cats, key=lambda k: (cats[k]["label"] != "chair", k))
        acc = [cats[k]["accuracy"] for k in names]
        colors = ["tab:green" if cats[k]["label"] == "chair" else "tab:blue" for k in names]
        fig, ax = plt.subplots(figsize=(max(5, 0.22 * len(names) + 1.5), 3.6))
        ax.bar(range(len(names)), acc, color=colors)
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels([f"{k} ({cats[k]['n']})" for k in names], rotation=75, fontsize=7, ha="right")
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("accuracy")
        ax.set_title("accuracy by category (green: chairs)")
        fig.tight_layout()
        p = out_dir / "per_category.png"
        fig.savefig(p, dpi=100)
        plt.close(fig)
        files.append(p)
    return files


def summary_text(metrics: dict) -> str:
    """A few plain lines for the terminal."""
    def f(x, fmt="{:.3f}"):
        return "n/a" if x is None else fmt.format(x)

    pose = metrics.get("pose") or {}
    t = metrics.get("time_s") or {}
    lines = [
        f"objects: {metrics.get('n_objects', 0)} ({metrics.get('n_chairs', 0)} chairs), errors: {metrics.get('n_errors', 0)}",
        f"accuracy {f(metrics.get('accuracy'))}  precision {f(metrics.get('precision'))}  "
        f"recall {f(metrics.get('recall'))}  F1 {f(metrics.get('f1'))}  AP {f(metrics.get('average_precision'))}",
        f"functional pose: precision {f(pose.get('precision'))}  recall {f(pose.get('recall'))}  "
        f"(TP {pose.get('true_positives', 0)}, FP {pose.get('false_positives', 0)}, FN {pose.get('false_negatives', 0)})",
        f"time per object: median {f(t.get('median'), '{:.2f}')} s, p90 {f(t.get('p90'), '{:.2f}')} s",
    ]
    wrong = [m for m in metrics.get("misclassified", [])]
    if wrong:
        lines.append("misclassified: " + ", ".join(f"{Path(m['file']).name} ({m['category']}, "
                                                   f"{'error' if m.get('error') else ('chair' if m['is_chair'] else 'non-chair')})"
                                                   for m in wrong[:30]))
    return "\n".join(lines)


# ---------------------------------------------------------------------- report.html
#: Renders, in the order the detail panel shows them (others follow, by name).
_RENDER_ORDER = ("functional_pose.png", "sitting.gif", "sitting.mp4", "stable_poses.png")
_MEDIA_SUFFIXES = (".png", ".gif", ".jpg", ".jpeg", ".webp", ".mp4", ".webm")
_STATUS_RANK = {"error": 0, "wrong": 1, "ok": 2}


def _render_id(file: str) -> str:
    """Folder name of an object's renders under ``renders/`` (as ``evaluate`` names it)."""
    try:
        from .evaluate import _safe_id
    except ImportError:  # pragma: no cover - evaluate is part of the package
        return "".join(c if c.isalnum() or c in "-_." else "_" for c in file)
    return _safe_id(file)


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


def _finite(x):
    """JSON-safe copy: non-finite floats become None (JSON has no NaN)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def _script_json(obj) -> str:
    """JSON for an inline ``<script type="application/json">``: nothing in it can end the tag."""
    text = json.dumps(_finite(obj), allow_nan=False, separators=(",", ":"))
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
        "up": fp.get("up_in_mesh_frame"), "up_true": r.get("up_true"), "stable_poses": poses,
        "warnings": r.get("warnings") or [],
        "hull_fidelity": (r.get("object") or {}).get("hull_fidelity"),
    }


def _metrics_table(metrics: dict) -> str:
    def f(key, fmt="{:.3f}", src=None):
        v = (src if src is not None else metrics).get(key)
        return "–" if v is None else (fmt.format(v) if isinstance(v, (int, float)) else html.escape(str(v)))

    pose = metrics.get("pose") or {}
    t = metrics.get("time_s") or {}
    items = [
        ("objects", f("n_objects", "{}")),
        ("chairs / non-chairs", f"{f('n_chairs', '{}')} / {f('n_non_chairs', '{}')}"),
        ("errors", f("n_errors", "{}")), ("accuracy", f("accuracy")), ("precision", f("precision")),
        ("recall", f("recall")), ("F1", f("f1")), ("average precision (S as score)", f("average_precision")),
        ("functional pose precision", f("precision", src=pose)), ("functional pose recall", f("recall", src=pose)),
        ("time per object (median / p90)", f"{f('median', '{:.2f}', t)} / {f('p90', '{:.2f}', t)} s"),
        ("preset / engine", f"{f('settings_preset', '{}')} / {f('engine', '{}')}"),
    ]
    return "".join(f"<tr><th scope='row'>{html.escape(k)}</th><td>{v}</td></tr>" for k, v in items)


def _confusion_table(metrics: dict) -> str:
    conf = metrics.get("confusion") or {}
    m = conf.get("matrix")
    if not m:
        return "<p>no labelled objects</p>"
    labels = conf.get("labels") or ["non_chair", "chair"]
    head = "".join(f"<th scope='col'>called {html.escape(str(l))}</th>" for l in labels)
    body = ""
    for i, l in enumerate(labels):
        cells = "".join(f"<td class='{'diag' if i == j else 'off'}'>{m[i][j]}</td>" for j in range(len(labels)))
        body += f"<tr><th scope='row'>{html.escape(str(l))}</th>{cells}</tr>"
    note = " (objects that failed count as called non_chair)" if metrics.get("n_errors") else ""
    return (f"<table class='confusion'><tr><th>label \\ verdict</th>{head}</tr>{body}</table>"
            f"<p class='note'>rows: label, columns: verdict{note}</p>")


def _category_table(metrics: dict) -> str:
    cats = metrics.get("by_category") or {}
    if not cats:
        return ""
    rows = "".join(
        f"<tr><td>{html.escape(k)}</td><td>{html.escape(str(v.get('label')))}</td><td>{v.get('n')}</td>"
        f"<td>{v.get('called_chair')}</td><td>{v.get('accuracy', 0):.2f}</td></tr>" for k, v in cats.items())
    return ("<h3>By category</h3><table class='cats'><tr><th>category</th><th>label</th><th>n</th>"
            f"<th>called chair</th><th>accuracy</th></tr>{rows}</table>")


_COLUMNS = (  # (header, sort type or "" for not sortable)
    ("render", ""), ("file", "str"), ("label", "str"), ("category", "str"), ("verdict", "str"),
    ("result", "rank"), ("S", "num"), ("N", "num"), ("poses", "num"), ("hull fill", "num"), ("time s", "num"),
)


def _hull_fill(r: dict):
    """The share of the footprint the collision hulls fill (``object.hull_fidelity``), or None."""
    f = (r.get("object") or {}).get("hull_fidelity") or {}
    return f.get("filled_share")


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
        file = str(r.get("file", ""))
        cells = [
            ("", thumb),
            (file.lower(), f"<span class='file' title='{esc(str(r.get('path') or file))}'>{esc(file)}</span>"
             + (f"<div class='errmsg'>{esc(str(r['error']))}</div>" if r.get("error") else "")),
            (str(r.get("label", "")), esc(str(r.get("label", "")))),
            (str(r.get("category", "")), esc(str(r.get("category", "")))),
            (_verdict_of(r), esc(_verdict_of(r))),
            (str(_STATUS_RANK[status]), f"<span class='badge {status}'>{status}</span>"),
            (S_v, S_txt), (N_v, N_txt), (P_v, P_txt), (F_v, F_txt), (T_v, T_txt),
        ]
        tds = "".join(f"<td data-v='{esc(v)}'>{c}</td>" for v, c in cells)
        out.append(f"<tr class='st-{status}' data-i='{i}' tabindex='0'>{tds}</tr>")
    return "\n".join(out), details


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:1.2em 1.5em;color:#222}
h1{margin:0 0 .3em}h2{margin:1.2em 0 .4em;font-size:1.2em}
table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #d4d4d4;padding:3px 7px;text-align:left}
th{background:#f3f3f3}.note{color:#666;font-size:12px;margin:.3em 0}
.top{display:flex;flex-wrap:wrap;gap:1.5em;align-items:flex-start}
.plots{display:flex;flex-wrap:wrap;gap:.8em;margin-top:1em}.plots img{max-height:300px;border:1px solid #eee}
table.confusion td{text-align:center;min-width:5em;font-weight:600}td.diag{background:#e3f3e3}td.off{background:#fbe4e4}
#notice{display:none;background:#fff3cd;border:1px solid #e0c36a;padding:.5em .8em;margin:.5em 0}
.wrap{display:flex;gap:1em;align-items:flex-start}
#objects-box{flex:1 1 55%;min-width:0;overflow-x:auto}
#objects th[data-type]{cursor:pointer;user-select:none;white-space:nowrap}
#objects th[data-type]:hover{background:#e6e6e6}
#objects th.asc::after{content:' \\25B2';font-size:10px}#objects th.desc::after{content:' \\25BC';font-size:10px}
#objects tbody tr{cursor:pointer}#objects tbody tr:hover{outline:2px solid #9bb8e0}
#objects tbody tr.selected{outline:3px solid #3a6fc4;background:#eaf1fb}
tr.st-wrong{background:#fdeaea}tr.st-error{background:#fff1d6}
img.thumb{width:96px;height:64px;display:block;object-fit:cover;object-position:50% 55%}.none{color:#aaa}
.file{font-family:ui-monospace,monospace;font-size:12px;word-break:break-all}
.errmsg{color:#9a4a00;font-size:11px;max-width:40em}
.badge{padding:0 6px;border-radius:8px;font-size:11px;font-weight:600}
.badge.ok{background:#d8f0d8;color:#1e6b2a}.badge.wrong{background:#f7caca;color:#8a1c1c}
.badge.error{background:#ffd98a;color:#6b4500}
#detail{flex:0 0 40%;position:sticky;top:.5em;max-height:calc(100vh - 1em);overflow:auto;border:1px solid #ccc;
 padding:.6em .9em;background:#fff;box-shadow:0 2px 10px rgba(0,0,0,.08)}
#detail[hidden]{display:none}#detail h3{margin:.2em 0 .4em;font-size:15px;word-break:break-all}
#detail figure{margin:.5em 0}#detail figure img,#detail figure video{max-width:100%;border:1px solid #eee}
#detail figcaption{font-size:11px;color:#666}#detail dl{display:grid;grid-template-columns:max-content 1fr;
 gap:2px 10px;font-size:13px;margin:.3em 0}#detail dt{color:#666}#detail dd{margin:0}
#detail .close{float:right;cursor:pointer;border:1px solid #bbb;background:#f6f6f6;border-radius:4px}
#detail pre{white-space:pre-wrap;background:#fff6e0;padding:.4em;font-size:12px}
"""

# Sorting, the detail panel and a self-check (images that did not load are reported on the page
# and as data attributes of <body>: data-images-total / -loaded / -failed, data-rows).
_JS = r"""
(function () {
  'use strict';
  var data = JSON.parse(document.getElementById('objects-data').textContent);
  var table = document.getElementById('objects');
  var tbody = table.tBodies[0];
  var panel = document.getElementById('detail');
  var sortCol = -1, sortDir = 1;

  function sortKey(tr, col, type) {
    var v = tr.cells[col].getAttribute('data-v');
    if (type === 'str') return v.toLowerCase();
    return v === '' ? null : parseFloat(v);
  }
  function sortBy(th) {
    var col = th.cellIndex, type = th.getAttribute('data-type');
    sortDir = (sortCol === col) ? -sortDir : 1;
    sortCol = col;
    var rows = Array.prototype.slice.call(tbody.rows);
    rows.sort(function (a, b) {
      var ka = sortKey(a, col, type), kb = sortKey(b, col, type);
      if (ka === null || kb === null) {            // missing values last, either direction
        if (ka !== kb) return ka === null ? 1 : -1;
      } else if (ka < kb) { return -sortDir; } else if (ka > kb) { return sortDir; }
      return a.getAttribute('data-i') - b.getAttribute('data-i');  // stable: default order
    });
    rows.forEach(function (r) { tbody.appendChild(r); });
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (c) { c.classList.remove('asc', 'desc'); });
    th.classList.add(sortDir > 0 ? 'asc' : 'desc');
    table.setAttribute('data-sorted', col + ':' + (sortDir > 0 ? 'asc' : 'desc'));
  }
  table.tHead.addEventListener('click', function (e) {
    var th = e.target.closest('th');
    if (th && th.getAttribute('data-type')) sortBy(th);
  });

  function el(tag, text, cls) {
    var e = document.createElement(tag);
    if (text !== undefined && text !== null) e.textContent = String(text);
    if (cls) e.className = cls;
    return e;
  }
  function fmt(x, digits) {
    if (x === null || x === undefined) return '–';
    if (typeof x === 'number') return digits === 0 ? String(x) : String(Number(x.toPrecision(digits || 3)));
    return String(x);
  }
  function show(i) {
    var o = data[i];
    if (!o) return;
    Array.prototype.forEach.call(tbody.rows, function (r) {
      r.classList.toggle('selected', +r.getAttribute('data-i') === i);
    });
    panel.innerHTML = '';
    var close = el('button', 'close ×', 'close');
    close.addEventListener('click', hide);
    panel.appendChild(close);
    panel.appendChild(el('h3', o.file));
    var dl = el('dl');
    function row(k, v) { dl.appendChild(el('dt', k)); dl.appendChild(el('dd', v)); }
    row('label', o.label); row('category', o.category || '–'); row('verdict', o.verdict + ' (' + o.status + ')');
    row('S', fmt(o.S)); row('N', fmt(o.N, 0)); row('candidate pose', fmt(o.candidate, 0));
    if (o.best_trial) {
      var b = o.best_trial;
      row('best trial', 'pose ' + b.pose_index + ', yaw ' + fmt(b.yaw_rad * 180 / Math.PI) + '°, J ' + fmt(b.J) +
          ', L ' + fmt(b.L) + ', H ' + fmt(b.H_m) + ' m, ' + b.end + ' after ' + b.steps + ' steps');
    }
    if (o.up) row('up (mesh frame)', o.up.map(function (v) { return fmt(v); }).join(', '));
    if (o.up_true) row('up (truth)', o.up_true.map(function (v) { return fmt(v); }).join(', '));
    if (o.hull_fidelity) {
      var hf = o.hull_fidelity;
      row('hull fill', fmt(100 * hf.filled_share) + ' % of the footprint (' + fmt(hf.filled_m2) + ' m²; ' +
          fmt(100 * hf.filled_share_before) + ' % before refinement, ' + hf.n_split + ' hulls split)');
    }
    row('time', fmt(o.time_s) + ' s');
    row('path', o.path || o.file);
    panel.appendChild(dl);
    if (o.error) panel.appendChild(el('pre', o.error + (o.error_detail ? '\n' + o.error_detail : '')));
    if (o.render_error) panel.appendChild(el('pre', 'render failed: ' + o.render_error));
    (o.warnings || []).forEach(function (w) { panel.appendChild(el('p', 'warning: ' + w, 'note')); });
    if (!o.renders.length && !o.render_error) panel.appendChild(el('p', 'no renders (evaluate with --render)', 'note'));
    o.renders.forEach(function (url) {
      var fig = el('figure'), name = decodeURIComponent(url.split('/').pop());
      var media;
      if (/\.(mp4|webm)$/i.test(url)) {
        media = el('video'); media.controls = true; media.loop = true; media.muted = true;
      } else {
        media = el('img'); media.alt = name;
      }
      media.src = url;
      var a = el('a'); a.href = url; a.target = '_blank'; a.appendChild(media);
      fig.appendChild(a); fig.appendChild(el('figcaption', name));
      panel.appendChild(fig);
    });
    if (o.stable_poses.length) {
      var t = el('table'), h = t.insertRow();
      ['#', 'status', 'N', 'mean H m', 'S', 'top m', 'drops'].forEach(function (s) { h.appendChild(el('th', s)); });
      o.stable_poses.forEach(function (p) {
        var r = t.insertRow();
        [p.i + (p.i === o.candidate ? ' ★' : ''), p.status, p.N === null ? '–' : p.N + '/' + p.n, fmt(p.H, 2),
         fmt(p.S), fmt(p.top, 2), fmt(p.drops, 0)].forEach(function (s) { r.insertCell().textContent = s; });
      });
      panel.appendChild(el('h4', 'stable poses')); panel.appendChild(t);
    }
    panel.hidden = false;
    panel.setAttribute('data-file', o.file);
    checkImages(panel, panel);
    if (history.replaceState) history.replaceState(null, '', '#obj=' + encodeURIComponent(o.file));
  }
  function hide() {
    panel.hidden = true;
    Array.prototype.forEach.call(tbody.rows, function (r) { r.classList.remove('selected'); });
    if (history.replaceState) history.replaceState(null, '', location.pathname + location.search);
  }
  tbody.addEventListener('click', function (e) {
    var tr = e.target.closest('tr');
    if (tr && !e.target.closest('a')) show(+tr.getAttribute('data-i'));
  });
  tbody.addEventListener('keydown', function (e) {
    var tr = e.target.closest('tr');
    if (tr && (e.key === 'Enter' || e.key === ' ')) { e.preventDefault(); show(+tr.getAttribute('data-i')); }
  });
  document.addEventListener('keydown', function (e) { if (e.key === 'Escape' && !panel.hidden) hide(); });

  // Self-check: count images that loaded (naturalWidth > 0) once they have all settled.
  function checkImages(root, target) {
    var imgs = Array.prototype.slice.call(root.querySelectorAll('img'));
    target.setAttribute('data-images-state', 'pending');
    return Promise.all(imgs.map(function (img) {
      return img.complete ? null : new Promise(function (ok) {
        img.addEventListener('load', ok); img.addEventListener('error', ok);
      });
    })).then(function () {
      var good = imgs.filter(function (img) { return img.naturalWidth > 0; });
      target.setAttribute('data-images-total', imgs.length);
      target.setAttribute('data-images-loaded', good.length);
      target.setAttribute('data-images-failed', imgs.length - good.length);
      target.setAttribute('data-images-state', 'done');
      return imgs.filter(function (img) { return img.naturalWidth === 0; });
    });
  }
  document.body.setAttribute('data-rows', tbody.rows.length);
  var m = /^#obj=(.*)$/.exec(location.hash);
  if (m) {
    var want = decodeURIComponent(m[1]);
    for (var i = 0; i < data.length; i++) if (data[i].file === want) {
      show(i);
      var tr = tbody.querySelector('tr[data-i="' + i + '"]');
      if (tr && tr.scrollIntoView) tr.scrollIntoView({block: 'center'});
      break;
    }
  }
  window.addEventListener('load', function () {
    checkImages(document, document.body).then(function (bad) {
      var eager = bad.filter(function (img) { return img.loading !== 'lazy'; });
      if (eager.length) {
        var n = document.getElementById('notice');
        n.textContent = eager.length + ' image(s) did not load (moved or missing files?), e.g. ' +
          eager[0].getAttribute('src');
        n.style.display = 'block';
      }
    });
  });
})();
"""


def write_report(rows: list[dict], metrics: dict, out_dir: Path) -> Path:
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
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plots = write_plots(metrics, out_dir)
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
<style>{_CSS}</style></head>
<body>
<h1>chair-imagination evaluation</h1>
<div id="notice" role="alert"></div>
<div class="top">
<div><h2>Metrics</h2><table class="metrics">{_metrics_table(metrics)}</table></div>
<div><h2>Confusion</h2>{_confusion_table(metrics)}{_category_table(metrics)}</div>
<div class="plots">{plot_imgs}</div>
</div>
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
<script>{_JS}</script>
</body></html>
"""
    p = out_dir / "report.html"
    tmp = p.with_suffix(".html.tmp")
    tmp.write_text(doc, encoding="utf-8")
    os.replace(tmp, p)
    return p
