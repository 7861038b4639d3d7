"""Pictures of one imagination: the functional pose, the stable poses, the sitting animation.

Modules: :mod:`.replay` (which trial to show, and re-running it with a recorder),
:mod:`.scene` (the options, the camera and the headless scene), :mod:`.figures` (the three
pictures and :func:`render_imagination`).

Everything here is headless: pybullet's software renderer (TinyRenderer, behind
:class:`~chair_imagination.physics.bullet.BulletRenderer`) in a private DIRECT-mode client (no
display, no GPU, no global pybullet connection), and Pillow for text and image files.  The
agent's motion is not stored by the pipeline, so the trial shown is *re-run* with :func:`chair_imagination.sitting.run_trial` and a recorder; trials are
deterministic, and the re-run is checked against the pipeline's record.

Frames and units: world z up, metres, floor at z = 0; in a sitting trial the agent faces +x, so
the three-quarter camera looks at the object from its front (+x) side.

Files written by :func:`render_imagination`:

``functional_pose.png``
    The object in its functional pose with the agent at rest in its best correct sitting (or,
    for a non-chair, the best attempt, marked as such), verdict, S and N.
``stable_poses.png``
    Contact sheet: every stable pose found, with its index, N (or status) and mean sitting height.
``sitting.gif``
    The same trial from the drop to rest (every ``gif_every_steps``-th physics step).
"""

from .figures import render_imagination
from .replay import Frame, ShownTrial, TrialRecording, choose_trial, record_trial
from .scene import RenderOptions

__all__ = ["render_imagination", "ShownTrial", "TrialRecording", "Frame", "choose_trial", "record_trial",
           "RenderOptions"]
