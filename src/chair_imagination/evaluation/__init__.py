"""Evaluating the method on labelled sets: run, metrics, report, calibration.

``evaluate(dataset, out_dir, settings)`` classifies every object of a ``labels.csv`` into a
resumable run folder (:mod:`.run`), one crash-contained process per object
(:mod:`.executors`, or :mod:`.ray` on a cluster), and writes its metrics (:mod:`.metrics`) and
``report.html`` (:mod:`.report`); :mod:`.calibrate` re-tunes the thresholds on a training run,
and :mod:`.rescore` re-decides a finished run under other thresholds.
"""

from .dataset import DatasetRow, read_labels
from .executors import LocalExecutor
from .metrics import compute_metrics, pose_correct, pose_error_deg, wilson_interval
from .results import ResultStore, read_results, save_trials
from .run import RENDER_MODES, evaluate, evaluate_one

__all__ = ["evaluate", "evaluate_one", "RENDER_MODES", "DatasetRow", "read_labels", "LocalExecutor",
           "ResultStore", "read_results", "save_trials", "compute_metrics", "pose_correct", "pose_error_deg",
           "wilson_interval"]
