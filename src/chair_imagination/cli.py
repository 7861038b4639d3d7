"""Command line: ``chair-imagination classify | evaluate | calibrate | rescore | synth | cache``.

Also ``python -m chair_imagination``.  Exit codes: 0 success, 2 bad input or settings (one line
on stderr), 1 internal error; ``evaluate`` exits 3 when the run finished but some objects got no
verdict (their error lines are in ``results.jsonl``).  Standard output carries only the
command's own output (``--json`` prints exactly one JSON object): C libraries that print
(pybullet, V-HACD) are sent to /dev/null.
"""

from __future__ import annotations

import io
import os
import sys
from enum import Enum
from pathlib import Path
from typing import Optional

import typer

from .settings import DEFAULT_PRESET, PRESETS

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Is it a chair? Imagine sitting on it (Wu, Misra, Chirikjian, ICRA 2020).")

#: ``evaluate``'s exit status when some objects ended in an error instead of a verdict.
EXIT_SOME_FAILED = 3


class Units(str, Enum):
    m = "m"
    cm = "cm"
    mm = "mm"
    inch = "in"


class Engine(str, Enum):
    pybullet = "pybullet"
    mujoco = "mujoco"


class ExecutorKind(str, Enum):
    local = "local"
    ray = "ray"


class RenderMode(str, Enum):
    none = "none"
    failures = "failures"
    all = "all"


#: The presets of :meth:`Settings.preset`, as the options' choices.
Preset = Enum("Preset", {name.replace("-", "_"): name for name in PRESETS}, type=str)

_PRESET_HELP = (f"Settings preset (default {DEFAULT_PRESET}; paper = Settings(), the paper's protocol). "
                "With --settings: the base the file's values override.")


def _version(value: bool) -> None:
    if value:
        from ._version import __version__
        from .pipeline import versions

        v = versions("mujoco")
        typer.echo(f"chair-imagination {__version__} (python {v['python']}, numpy {v['numpy']}, "
                   f"trimesh {v['trimesh']}, mujoco {v.get('mujoco', '-')}, pybullet {v.get('pybullet', '-')}, "
                   f"coacd {v.get('coacd', '-')})")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version (and the engines' versions) and exit.")) -> None:
    """Is it a chair? Imagine sitting on it (Wu, Misra, Chirikjian, ICRA 2020)."""


def _reserve_stdout() -> None:
    """Point fd 1 at /dev/null and keep Python's sys.stdout on the real standard output."""
    if getattr(_reserve_stdout, "done", False):
        return
    try:
        sys.stdout.flush()
        real = os.dup(1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
        sys.stdout = io.TextIOWrapper(os.fdopen(real, "wb", buffering=0), encoding="utf-8",
                                      line_buffering=True, write_through=True)
    except (OSError, ValueError, AttributeError):
        return  # not a real file descriptor (e.g. under a test runner's capture): nothing to guard
    _reserve_stdout.done = True


def _fail(message: str, code: int = 2) -> "typer.Exit":
    typer.echo(f"chair-imagination: {message}", err=True)
    return typer.Exit(code)


def load_settings(settings_file: Optional[Path], preset, engine: Optional[Engine],
                  workers: Optional[int], seed: Optional[int]):
    """Settings from a preset and/or a TOML file, with command-line overrides on top."""
    from .settings import Settings

    preset = getattr(preset, "value", preset)

    if settings_file is not None:
        # The file overrides the preset given on the command line (or its own ``preset`` key,
        # or the default preset).
        s = Settings.from_toml(settings_file, base=preset or DEFAULT_PRESET)
    else:
        s = Settings.preset(preset or DEFAULT_PRESET)
    changes = {}
    if engine is not None:
        changes["engine"] = engine.value
    if workers is not None:
        changes["workers"] = workers
    if seed is not None:
        changes["seed"] = seed
    return s.replace(**changes) if changes else s


@app.command()
def classify(
    mesh: Optional[Path] = typer.Argument(None, help="Mesh file (OBJ, OFF, STL, PLY, GLB/GLTF). "
                                          "Default: the example chair bundled with the package."),
    json_out: bool = typer.Option(False, "--json", help="Print exactly one JSON object."),
    units: Units = typer.Option(Units.m, "--units", help="Unit of the file's coordinates."),
    scale: float = typer.Option(1.0, "--scale", help="Extra uniform scale factor."),
    settings_file: Optional[Path] = typer.Option(None, "--settings", help="TOML settings file."),
    preset: Optional[Preset] = typer.Option(None, "--preset", help=_PRESET_HELP),
    engine: Optional[Engine] = typer.Option(None, "--engine", help="Physics engine (default: the preset's)."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="Processes for the sitting trials."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Seed of every random choice."),
    render: Optional[Path] = typer.Option(None, "--render", help="Write renders of the imagination to this folder."),
    export_upright: Optional[Path] = typer.Option(
        None, "--export-upright",
        help="For a chair: write the mesh (metres) turned into its functional pose to this file (.glb, .obj, "
             ".ply or .stl): z up, lowest point on z = 0, the OBB centre on the z axis, a sitter facing +x."),
    export_scene: Optional[Path] = typer.Option(
        None, "--export-scene",
        help="Write the imagined sitting as a glTF scene (.glb): the object as it rested, the body in its best "
             "sitting (a non-chair: its best attempt) and a marker with a facing arrow per seat."),
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks of internal errors."),
):
    """Decide whether MESH is a chair, and how to stand it so a person can sit."""
    _reserve_stdout()
    from .io import InputError
    from .pipeline import UPRIGHT_SUFFIXES, default_example, imagine
    from .settings import SettingsError

    path = mesh if mesh is not None else default_example()
    if export_upright is not None and export_upright.suffix.lower() not in UPRIGHT_SUFFIXES:
        raise _fail(f"{export_upright}: --export-upright writes {', '.join(UPRIGHT_SUFFIXES)} files")
    if export_scene is not None and export_scene.suffix.lower() != ".glb":
        raise _fail(f"{export_scene}: --export-scene writes a .glb file")
    keep = render is not None or export_upright is not None or export_scene is not None
    try:
        s = load_settings(settings_file, preset, engine, workers, seed)
        with _StageProgress(enabled=not json_out) as progress:
            result = imagine(path, s, units=units.value, scale=scale, keep=keep, progress=progress)
    except (InputError, SettingsError) as exc:
        raise _fail(str(exc))
    except Exception as exc:  # noqa: BLE001 - one line unless --debug
        if debug:
            raise
        raise _fail(f"{path}: internal error: {type(exc).__name__}: {exc}", code=1)
    verdict = result.verdict if keep else result
    if export_upright is not None:
        _export_upright(result, export_upright, quiet=json_out)
    if export_scene is not None:
        _export_scene(result, export_scene, quiet=json_out, debug=debug)
    if render is not None:
        from .render import render_imagination

        try:
            files = render_imagination(result, render)
        except Exception as exc:  # noqa: BLE001
            if debug:
                raise
            raise _fail(f"{render}: could not render: {type(exc).__name__}: {exc}", code=1)
        if not json_out:
            typer.echo("renders: " + ", ".join(str(f) for f in files), err=True)
    if json_out:
        sys.stdout.write(verdict.to_json() + "\n")
    else:
        sys.stdout.write(verdict.summary() + "\n")


def _export_upright(im, out: Path, quiet: bool) -> None:
    """Write the imagination's mesh in its functional pose (a chair), or say why not."""
    from .pipeline import export_upright

    try:
        written = export_upright(im, out)
    except OSError as exc:
        raise _fail(f"{out}: could not write: {exc.strerror or exc}")
    if written is None:
        typer.echo(f"{out}: not written: not a chair, so no functional pose", err=True)
    elif not quiet:
        typer.echo(f"upright mesh: {out}", err=True)


def _export_scene(im, out: Path, quiet: bool, debug: bool) -> None:
    """Write the imagined sitting as a glTF scene, or say why not."""
    from .render.gltf import export_scene

    try:
        export_scene(im, out)
    except OSError as exc:
        raise _fail(f"{out}: could not write: {exc.strerror or exc}")
    except ValueError as exc:  # no stable pose: nothing to show
        typer.echo(f"{out}: not written: {exc}", err=True)
        return
    except Exception as exc:  # noqa: BLE001
        if debug:
            raise
        raise _fail(f"{out}: could not build the scene: {type(exc).__name__}: {exc}", code=1)
    if not quiet:
        typer.echo(f"scene: {out}", err=True)


class _StageProgress:
    """Rich progress bars of the stages on stderr, only when stderr is a terminal.

    Used as ``with _StageProgress() as progress: imagine(..., progress=progress)``; off a
    terminal (a pipe, a log file) ``progress`` is None and nothing is drawn.
    """

    def __init__(self, enabled: bool = True):
        self.enabled = enabled and sys.stderr.isatty()
        self.bar = None
        self.tasks: dict = {}

    def __enter__(self):
        if not self.enabled:
            return None
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.bar = Progress(TextColumn("{task.description:14s}"), BarColumn(), MofNCompleteColumn(),
                            TimeElapsedColumn(), console=Console(file=sys.stderr), transient=False)
        self.bar.start()
        return self.update

    def update(self, stage: str, done: int, total: int) -> None:
        if stage not in self.tasks:
            self.tasks[stage] = self.bar.add_task(stage, total=total)
        self.bar.update(self.tasks[stage], completed=done, total=total)

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.stop()


@app.command()
def evaluate(
    dataset: Path = typer.Argument(..., help="Folder holding labels.csv (file, label[, category, up_x, up_y, up_z])."),
    out: Path = typer.Option(..., "--out", help="Output folder (resumable: rerun into it to continue)."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1,
                                          help="Objects evaluated in parallel (default 1; with --executor ray: "
                                               "the cluster's CPUs)."),
    settings_file: Optional[Path] = typer.Option(None, "--settings", help="TOML settings file."),
    preset: Optional[Preset] = typer.Option(None, "--preset", help=_PRESET_HELP),
    engine: Optional[Engine] = typer.Option(None, "--engine", help="Physics engine (default: the preset's)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Seed of every random choice (default: the preset's, 0)."),
    timeout: float = typer.Option(1800.0, "--timeout", help="Per-object time limit (s)."),
    limit: Optional[int] = typer.Option(None, "--limit", help="Only the first N objects."),
    export_upright: bool = typer.Option(
        False, "--export-upright",
        help="Write every object called chair in its functional pose to OUT/upright/<id>.glb (z up, on the "
             "floor, a sitter facing +x): an asset library, auto-oriented."),
    render: RenderMode = typer.Option("failures", "--render",
                                      help="Which objects to render into OUT/renders/ for the report: failures "
                                           "(every misclassified object; the default), all, or none."),
    executor: ExecutorKind = typer.Option(ExecutorKind.local, "--executor",
                                          help="local (forked processes) or ray (a Ray cluster; see docs/ray.md)."),
    address: Optional[str] = typer.Option(None, "--address",
                                          help="Ray cluster: HOST:PORT, auto or ray://HOST:10001 "
                                               "(with --executor ray; default: a local Ray)."),
):
    """Classify every object of a labelled set and report accuracy and functional-pose metrics.

    Exit status: 0 when every object got a verdict, 3 when the run finished but some objects
    ended in an error (listed in results.jsonl), 2 for a bad dataset, folder or settings.
    """
    _reserve_stdout()
    import contextlib

    from .evaluation import evaluate as run_evaluation
    from .io import InputError
    from .evaluation.report import summary_text
    from .settings import SettingsError

    ex = None
    if executor is ExecutorKind.ray:
        try:
            from .evaluation.ray import RayExecutor

            ex = RayExecutor(address, workers=workers, timeout_s=timeout)
        except ImportError as exc:
            raise _fail(str(exc))
    elif address is not None:
        raise _fail("--address needs --executor ray")
    try:
        s = load_settings(settings_file, preset, engine, None, seed)
        # Ray prints its workers' crash notices on stdout: keep stdout for the summary.
        with contextlib.redirect_stdout(sys.stderr) if ex is not None else contextlib.nullcontext():
            metrics = run_evaluation(dataset, out, s, workers=workers or 1, timeout_s=timeout, executor=ex,
                                     progress=True, limit=limit, render=render.value,
                                     notify=lambda message: typer.echo(message, err=True),
                                     export_upright=export_upright)
    except (InputError, SettingsError) as exc:
        raise _fail(str(exc))
    sys.stdout.write(summary_text(metrics) + "\n")
    sys.stdout.write(f"results: {out}/results.jsonl, metrics: {out}/metrics.json, report: {out}/report.html\n")
    if metrics.get("n_errors"):
        typer.echo(f"{metrics['n_errors']} of {metrics.get('n_objects', 0)} objects got no verdict "
                   f"(see their error lines in {out}/results.jsonl)", err=True)
        raise typer.Exit(EXIT_SOME_FAILED)


@app.command()
def calibrate(
    trainset: Path = typer.Argument(..., help="Training set folder holding labels.csv."),
    out: Path = typer.Option(..., "--out", help="Settings file to write (TOML)."),
    workers: int = typer.Option(1, "--workers", min=1, help="Training objects simulated in parallel."),
    settings_file: Optional[Path] = typer.Option(None, "--settings", help="Base settings (TOML)."),
    preset: Optional[Preset] = typer.Option(None, "--preset", help=_PRESET_HELP),
    engine: Optional[Engine] = typer.Option(None, "--engine", help="Physics engine (default: the preset's)."),
    work: Optional[Path] = typer.Option(None, "--work", help="Folder for the training simulation (resumable)."),
):
    """Tune the sitting-model and decision thresholds on a labelled training set."""
    _reserve_stdout()
    from .evaluation.calibrate import calibrate as run_calibration
    from .io import InputError
    from .settings import SettingsError

    try:
        base = load_settings(settings_file, preset, engine, None, None)
        report = run_calibration(trainset, out, base, work_dir=work, workers=workers, progress=True)
    except (InputError, SettingsError) as exc:
        raise _fail(str(exc))
    p = report["params"]
    sys.stdout.write(
        f"training objects right: {report['right_before']} -> {report['right_after']} of {report['n_objects']}\n"
        + "thresholds: " + ", ".join(f"{k}={v:g}" for k, v in p.items()) + "\n"
        + f"wrote {out}\n")


def _parse_set(items: list[str]) -> dict:
    """``section.key=value`` pairs as a nested dict; values read as TOML (``4``, ``0.3``,
    ``[0.3, 0.65]``, ``"paper"``), else as a bare string."""
    import tomllib

    out: dict = {}
    for item in items:
        key, sep, raw = item.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or not name:
            raise ValueError(f"--set {item!r}: expected SECTION.NAME=VALUE (e.g. affordance.P_thr=4)")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()
        out.setdefault(section, {})[name] = value
    return out


@app.command()
def rescore(
    run: Path = typer.Argument(..., help="A run folder written by `evaluate` (results.jsonl, run.json, trials/)."),
    settings_file: Optional[Path] = typer.Option(
        None, "--settings", help="TOML settings to re-decide with (default: the run's own; a file without "
                                 "a preset key starts from the run's preset)."),
    set_: list[str] = typer.Option([], "--set", help="SECTION.NAME=VALUE on top, e.g. affordance.P_thr=4 "
                                   "(repeatable; affordance and decision thresholds only)."),
    json_out: bool = typer.Option(False, "--json", help="Print exactly one JSON object."),
):
    """Re-decide a finished evaluation under other thresholds, from its stored trials (no simulation).

    Prints the run's metrics and the variant's, and every object whose verdict, N or
    candidate pose changes.  Settings that change the simulation (body, drops, engine, early
    stops) are refused: run `evaluate` again for those.
    """
    _reserve_stdout()
    import json

    from .evaluation.rescore import rescore_run
    from .evaluation.results import read_run_settings
    from .io import InputError
    from .settings import Settings, SettingsError

    try:
        variant = read_run_settings(run)
        if settings_file is not None:  # the file's values over its own preset, else the run's
            variant = Settings.from_toml(settings_file, base=variant.preset_name)
        if set_:
            variant = variant.replace(**_parse_set(set_))
        out = rescore_run(run, variant)
    except (InputError, SettingsError, ValueError) as exc:
        raise _fail(str(exc))
    if json_out:
        sys.stdout.write(json.dumps(out, default=float) + "\n")
        return
    sys.stdout.write(_rescore_text(out))


def _rescore_text(out: dict) -> str:
    """``rescore``'s human-readable summary."""
    def fmt(v) -> str:
        return "-" if v is None else f"{v:.3f}"

    m0, m1 = out["metrics"]["run"], out["metrics"]["variant"]
    lines = [f"{out['run']}: {out['n_rescored']} of {out['n_objects']} objects re-scored from their stored trials "
             f"(the run's settings give {out['run_reproduced']} of them their stored verdict, N and S)"]
    changed = out["settings_changed"]
    lines.append("changed: " + (", ".join(f"{k} {v[0]} -> {v[1]}" for k, v in changed.items()) or "nothing"))
    rows = [("accuracy", "accuracy"), ("precision", "precision"), ("recall", "recall"), ("AP", "average_precision")]
    lines.append(f"{'':24s}{'run':>10s}{'variant':>10s}")
    for name, key in rows:
        lines.append(f"{name:24s}{fmt(m0.get(key)):>10s}{fmt(m1.get(key)):>10s}")
    p0, p1 = m0.get("pose") or {}, m1.get("pose") or {}
    for name, key in (("pose precision", "precision"), ("pose recall", "recall")):
        lines.append(f"{name:24s}{fmt(p0.get(key)):>10s}{fmt(p1.get(key)):>10s}")
    lines.append(f"{len(out['changes'])} object(s) change:")
    for c in out["changes"]:
        verdict = " -> ".join("chair" if v else "non-chair" for v in c["is_chair"])
        pose = "" if c["pose_right"] is None or c["label"] != "chair" else \
            "  pose " + " -> ".join("right" if v else "wrong" for v in c["pose_right"])
        lines.append(f"  {c['file']} ({c['label']}{', ' + c['category'] if c.get('category') else ''}): "
                     f"N {c['correct_sittings'][0]} -> {c['correct_sittings'][1]}, "
                     f"S {c['sitting_quality'][0]:.2f} -> {c['sitting_quality'][1]:.2f}, {verdict}{pose}")
    if out["approximate"]:
        lines.append("note: the run used trial-skipping shortcuts (" + ", ".join(out["trial_skipping_shortcuts"])
                     + "); the trials they left unsimulated stay so, and a looser test can gain only where "
                     "trials exist")
    return "\n".join(lines) + "\n"


@app.command()
def cache(
    clear: bool = typer.Option(False, "--clear", help="Delete the cached decompositions."),
    settings_file: Optional[Path] = typer.Option(
        None, "--settings", help="TOML settings file whose preprocess.cache_dir names the folder."),
):
    """Where the convex-decomposition cache is, how big it is, and (with --clear) empty it.

    The folder is ``preprocess.cache_dir`` if a settings file sets it, else
    ``$CHAIR_IMAGINATION_CACHE``, else ``$XDG_CACHE_HOME/chair-imagination`` (default
    ``~/.cache/chair-imagination``).  Only the cache's own entries are deleted.
    """
    from .preprocess import cache_dir, cache_entries
    from .settings import SettingsError

    try:
        s = load_settings(settings_file, None, None, None, None)
    except SettingsError as exc:
        raise _fail(str(exc))
    folder = cache_dir(s.preprocess)
    entries = cache_entries(folder)
    size = sum(f.stat().st_size for f in entries)
    if not clear:
        sys.stdout.write(f"{folder}: {len(entries)} decompositions, {size / 2**20:.1f} MiB\n")
        return
    removed = 0
    for f in entries:
        try:
            f.unlink()
            removed += 1
        except FileNotFoundError:  # another process removed it first
            pass
        except OSError as exc:
            raise _fail(f"{f}: could not delete: {exc.strerror or exc}")
    sys.stdout.write(f"{folder}: deleted {removed} decompositions ({size / 2**20:.1f} MiB)\n")


class SoupLevel(str, Enum):
    none = "none"
    mild = "mild"
    heavy = "heavy"


@app.command()
def synth(
    out: Path = typer.Argument(..., help="Output folder (meshes/ and labels.csv)."),
    n: int = typer.Option(200, "--n", min=1, help="Number of objects."),
    seed: int = typer.Option(0, "--seed", help="Dataset seed."),
    chair_fraction: float = typer.Option(0.35, "--chair-fraction", min=0.0, max=1.0,
                                         help="Share of chairs among the objects."),
    soup: SoupLevel = typer.Option(
        SoupLevel.none, "--soup",
        help="Write objects as exporters' triangle soup: none (clean primitives, the default), mild "
             "(6k-15k faces, tens to hundreds of open pieces) or heavy (40k-85k faces, hundreds to "
             "thousands of pieces: open shells, duplicated shells, gaps, piping, buttons). Label, size and "
             "seat stay; labels.csv gets a 'soup' column."),
    soup_fraction: Optional[float] = typer.Option(
        None, "--soup-fraction", min=0.0, max=1.0,
        help="With --soup mild|heavy: the fraction of objects written as soup, per label (default 1: all)."),
):
    """Write a labelled synthetic furniture set (randomly oriented, mixed formats)."""
    if soup_fraction is not None and soup is SoupLevel.none:
        raise _fail("--soup-fraction needs --soup mild or --soup heavy")
    _reserve_stdout()
    from .synthetic import generate_dataset

    rows = generate_dataset(out, n, seed, chair_fraction=chair_fraction, soup=soup.value,
                            soup_fraction=1.0 if soup_fraction is None else soup_fraction)
    chairs = sum(r["label"] == "chair" for r in rows)
    n_soup = sum(r.get("soup", "none") != "none" for r in rows)
    extra = f", {n_soup} as {soup.value} soup" if soup is not SoupLevel.none else ""
    sys.stdout.write(f"wrote {len(rows)} objects ({chairs} chairs{extra}) to {out}/labels.csv\n")


def main() -> None:  # pragma: no cover - console entry point alternative
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
