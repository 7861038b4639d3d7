"""Plots and a readable summary of an evaluation run (matplotlib, static HTML)."""

from __future__ import annotations

import html
import json
from pathlib import Path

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


def write_report(rows: list[dict], metrics: dict, out_dir: Path) -> Path:
    """``report.html``: the metrics, the plots and one table row per object (errors first)."""
    out_dir = Path(out_dir)
    plots = write_plots(metrics, out_dir)
    esc = html.escape
    cat_rows = "".join(
        f"<tr><td>{esc(k)}</td><td>{esc(str(v['label']))}</td><td>{v['n']}</td><td>{v['called_chair']}</td>"
        f"<td>{v['accuracy']:.2f}</td></tr>" for k, v in (metrics.get("by_category") or {}).items())
    ordered = sorted(rows, key=lambda r: (not r.get("error"), r.get("label") != r.get("is_chair_label"), r.get("file")))
    obj_rows = []
    for r in ordered:
        verdict = "error" if r.get("error") else ("chair" if r.get("is_chair") else "non_chair")
        ok = "" if r.get("error") else ("ok" if (verdict == r.get("label")) else "wrong")
        obj_rows.append(
            f"<tr class='{ok or 'err'}'><td>{esc(r['file'])}</td><td>{esc(r.get('label', ''))}</td>"
            f"<td>{esc(r.get('category', ''))}</td><td>{verdict}</td>"
            f"<td>{(r.get('sitting_quality') or 0):.3g}</td><td>{r.get('correct_sittings', '')}</td>"
            f"<td>{((r.get('timings_s') or {}).get('total') or 0):.1f}</td>"
            f"<td>{esc(r.get('error') or '')}</td></tr>")
    imgs = "".join(f"<img src='{p.name}' alt='{p.stem}'>" for p in plots)
    doc = f"""<!doctype html><html><head><meta charset="utf-8"><title>chair-imagination report</title>
<style>body{{font-family:sans-serif;margin:1.5em}}table{{border-collapse:collapse;font-size:13px}}
td,th{{border:1px solid #ccc;padding:2px 6px}}tr.wrong{{background:#fdd}}tr.err{{background:#fec}}
img{{max-height:360px;margin-right:1em}}</style></head><body>
<h1>chair-imagination evaluation</h1>
<pre>{esc(summary_text(metrics))}</pre>
<div>{imgs}</div>
<h2>By category</h2><table><tr><th>category</th><th>label</th><th>n</th><th>called chair</th><th>accuracy</th></tr>{cat_rows}</table>
<h2>Objects</h2><table id="objects"><tr><th>file</th><th>label</th><th>category</th><th>verdict</th><th>S</th><th>N</th><th>time s</th><th>error</th></tr>
{''.join(obj_rows)}</table>
<script type="application/json" id="metrics">{esc(json.dumps({k: v for k, v in metrics.items() if k != 'pr_curve'}))}</script>
</body></html>"""
    p = out_dir / "report.html"
    p.write_text(doc)
    return p
