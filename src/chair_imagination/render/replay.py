"""Which trial a picture shows, and re-running it with a recorder (trials are deterministic;
the re-run is checked against the pipeline's record)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..sitting import run_trial, trial_world



# ---------------------------------------------------------------------- which trial to show
@dataclass(frozen=True)
class ShownTrial:
    """The sitting trial a render shows.

    Attributes
    ----------
    pose_index : int
        Stable pose (index into ``Imagination.poses`` and ``.outcomes``).
    trial_index : int
        Index into ``outcomes[pose_index].trials``.
    is_chair : bool
        The verdict; when False the trial is the *best attempt*.
    correct : bool
        Whether that trial is a correct sitting.
    """

    pose_index: int
    trial_index: int
    is_chair: bool
    correct: bool


def choose_trial(im) -> ShownTrial | None:
    """The trial to show for an :class:`~chair_imagination.pipeline.Imagination`.

    A chair: the candidate pose's best correct sitting (highest 1/(J·L), the verdict's
    ``best_trial``).  A non-chair whose candidate pose has correct sittings: the same (the
    candidate's lowest-J·L correct sitting; it did not pass the decision rule).  A non-chair with
    no correct sitting anywhere: the trial of lowest J·L over every evaluated pose.  ``None`` when
    no trial ran at all (no stable pose, or every pose skipped).
    """
    v = im.verdict
    cand = v.candidate_pose_index
    if cand is not None and im.outcomes[cand].best_trial is not None:
        o = im.outcomes[cand]
        return ShownTrial(cand, int(o.best_trial), bool(v.is_chair), True)
    best, best_jl = None, math.inf
    for o in im.outcomes:
        for i, sc in enumerate(o.trial_scores):
            jl = float(sc.J) * float(sc.L)
            if math.isfinite(jl) and jl < best_jl:
                best, best_jl = (o.index, i, bool(sc.correct)), jl
    if best is None:
        return None
    return ShownTrial(best[0], best[1], bool(v.is_chair), best[2])


# ---------------------------------------------------------------------- re-running a trial
@dataclass(frozen=True)
class Frame:
    """State of the world at one step: object pose and the agent's link frames (world, metres)."""

    step: int
    object_com_m: np.ndarray
    R_world_obb: np.ndarray
    link_positions_m: np.ndarray  # (18, 3)
    R_world_link: np.ndarray  # (18, 3, 3)


@dataclass(frozen=True)
class TrialRecording:
    """A re-run trial: its frames, its raw record and whether it matches the pipeline's.

    Attributes
    ----------
    frames : list of Frame
        Step 0 (the drop), every ``every_steps``-th step, and the last step.
    trial : SittingTrial
        The re-run's record.
    reproduced : bool
        Same number of steps and bitwise-equal final joint positions as the pipeline's record.
    """

    frames: list
    trial: object
    reproduced: bool


def _snapshot(world, body: int, who: int, step: int) -> Frame:
    com, R = world.object_pose(body)
    pos, rot = world.link_frames(who)
    return Frame(step, np.array(com, float), np.array(R, float), np.array(pos, float), np.array(rot, float))


def record_trial(im, pose_index: int, trial_index: int, every_steps: int = 8) -> TrialRecording:
    """Re-run one trial of ``im`` in a fresh world, keeping every ``every_steps``-th frame.

    The recorder only reads state, so the re-run follows the pipeline's trial exactly; a
    mismatch (a different engine build, a changed setting) is reported in ``reproduced``.  A
    trial whose record was copied from a symmetric twin (``twin_of``, yaw folding) is re-run at
    the yaw that was actually simulated.
    """
    stored = im.outcomes[pose_index].trials[trial_index]
    frames: list[Frame] = []
    ids: dict = {}

    def recorder(world, body, who, step):
        ids["body"], ids["who"] = body, who
        if step % every_steps == 0:
            frames.append(_snapshot(world, body, who, step))

    spec = stored.spec
    world = trial_world(im.settings)
    try:
        trial = run_trial(world, im.obj, im.poses[pose_index], im.agent, spec, im.settings,
                          recorder=recorder)
        # run_trial leaves the world as it ended: take the resting state if it was not sampled.
        if not frames or frames[-1].step != trial.steps:
            frames.append(_snapshot(world, ids["body"], ids["who"], trial.steps))
    finally:
        world.close()
    reproduced = (trial.steps == stored.steps
                  and np.array_equal(np.asarray(trial.joint_positions), np.asarray(stored.joint_positions)))
    return TrialRecording(frames, trial, bool(reproduced))
