"""Command line: ``chair-imagination classify | evaluate | calibrate | synth``.

Exit codes: 0 success, 2 bad input or settings (one line on stderr), 1 internal error.
Standard output carries only the command's own output (``--json`` prints exactly one JSON
object): C libraries that print (pybullet, V-HACD) are sent to /dev/null.
"""

from __future__ import annotations

import io
import os
import sys
from enum import Enum
from pathlib import Path
from typing import Optional

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Is it a chair? Imagine sitting on it (Wu, Misra, Chirikjian, ICRA 2020).")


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


#: The preset the commands run when none is given (``Settings()`` itself is the paper).
DEFAULT_PRESET = "fast"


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


def load_settings(settings_file: Optional[Path], preset: Optional[str], engine: Optional[Engine],
                  workers: Optional[int], seed: Optional[int]):
    """Settings from a preset and/or a TOML file, with command-line overrides on top."""
    from .settings import Settings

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
    preset: Optional[str] = typer.Option(None, "--preset", help="fast (default), faithful, paper, paper-fast, reference or ci."),
    engine: Optional[Engine] = typer.Option(None, "--engine", help="Physics engine."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, help="Processes for the sitting trials."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Seed of every random choice."),
    render: Optional[Path] = typer.Option(None, "--render", help="Write renders of the imagination to this folder."),
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks of internal errors."),
):
    """Decide whether MESH is a chair, and how to stand it so a person can sit."""
    _reserve_stdout()
    from .mesh import InputError
    from .pipeline import default_example, imagine
    from .settings import SettingsError

    path = mesh if mesh is not None else default_example()
    try:
        s = load_settings(settings_file, preset, engine, workers, seed)
        progress = None if json_out else _stage_printer()
        result = imagine(path, s, units=units.value, scale=scale, keep=render is not None, progress=progress)
    except (InputError, SettingsError) as exc:
        raise _fail(str(exc))
    except Exception as exc:  # noqa: BLE001 - one line unless --debug
        if debug:
            raise
        raise _fail(f"{path}: internal error: {type(exc).__name__}: {exc}", code=1)
    verdict = result.verdict if render is not None else result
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


def _stage_printer():
    if not sys.stderr.isatty():
        return None

    def show(stage: str, done: int, total: int) -> None:
        sys.stderr.write(f"\r{stage}: {done}/{total}   ")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


@app.command()
def evaluate(
    dataset: Path = typer.Argument(..., help="Folder holding labels.csv (file, label[, category, up_x, up_y, up_z])."),
    out: Path = typer.Option(..., "--out", help="Output folder (resumable: rerun into it to continue)."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1,
                                          help="Objects evaluated in parallel (default 1; with --executor ray: "
                                               "the cluster's CPUs)."),
    settings_file: Optional[Path] = typer.Option(None, "--settings", help="TOML settings file."),
    preset: Optional[str] = typer.Option(None, "--preset", help="fast (default), faithful, paper, paper-fast, reference or ci."),
    engine: Optional[Engine] = typer.Option(None, "--engine", help="Physics engine."),
    seed: Optional[int] = typer.Option(None, "--seed"),
    timeout: float = typer.Option(1800.0, "--timeout", help="Per-object time limit (s)."),
    limit: Optional[int] = typer.Option(None, "--limit", help="Only the first N objects."),
    render: bool = typer.Option(False, "--render", help="Render every object into OUT/renders/ (for the report)."),
    executor: ExecutorKind = typer.Option(ExecutorKind.local, "--executor",
                                          help="local (forked processes) or ray (a Ray cluster; see docs/ray.md)."),
    address: Optional[str] = typer.Option(None, "--address",
                                          help="Ray cluster: HOST:PORT, auto or ray://HOST:10001 "
                                               "(with --executor ray; default: a local Ray)."),
):
    """Classify every object of a labelled set and report accuracy and functional-pose metrics."""
    _reserve_stdout()
    import contextlib

    from .evaluate import evaluate as run_evaluation
    from .mesh import InputError
    from .report import summary_text
    from .settings import SettingsError

    ex = None
    if executor is ExecutorKind.ray:
        try:
            from .ray_executor import RayExecutor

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
                                     progress=True, limit=limit, render=render)
    except (InputError, SettingsError) as exc:
        raise _fail(str(exc))
    sys.stdout.write(summary_text(metrics) + "\n")
    sys.stdout.write(f"results: {out}/results.jsonl, metrics: {out}/metrics.json, report: {out}/report.html\n")


@app.command()
def calibrate(
    trainset: Path = typer.Argument(..., help="Training set folder holding labels.csv."),
    out: Path = typer.Option(..., "--out", help="Settings file to write (TOML)."),
    workers: int = typer.Option(1, "--workers", min=1),
    settings_file: Optional[Path] = typer.Option(None, "--settings", help="Base settings (TOML)."),
    preset: Optional[str] = typer.Option(None, "--preset", help="Base preset (default: fast)."),
    engine: Optional[Engine] = typer.Option(None, "--engine"),
    work: Optional[Path] = typer.Option(None, "--work", help="Folder for the training simulation (resumable)."),
):
    """Tune the sitting-model and decision thresholds on a labelled training set."""
    _reserve_stdout()
    from .calibrate import calibrate as run_calibration
    from .mesh import InputError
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


class SoupLevel(str, Enum):
    none = "none"
    mild = "mild"
    heavy = "heavy"


@app.command()
def synth(
    out: Path = typer.Argument(..., help="Output folder (meshes/ and labels.csv)."),
    n: int = typer.Option(200, "--n", min=1, help="Number of objects."),
    seed: int = typer.Option(0, "--seed", help="Dataset seed."),
    chair_fraction: float = typer.Option(0.35, "--chair-fraction", min=0.0, max=1.0),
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
