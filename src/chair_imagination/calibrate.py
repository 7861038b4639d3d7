"""Moved to :mod:`chair_imagination.evaluation.calibrate` (this name keeps working, with a DeprecationWarning)."""

from ._moved import alias

alias(__name__, "chair_imagination.evaluation.calibrate", globals())
