"""Moved to :mod:`chair_imagination.io` (this name keeps working, with a DeprecationWarning)."""

from ._moved import alias

alias(__name__, "chair_imagination.io.load", globals())
