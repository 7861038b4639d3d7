"""chair-imagination: is it a chair?  Imagine sitting on it.

A re-implementation of "Is That a Chair? Imagining Affordances Using Simulations of an
Articulated Human Body" (Wu, Misra, Chirikjian, ICRA 2020)::

    from chair_imagination import imagine, Settings
    verdict = imagine("armchair.glb")                    # the default preset, "fast"
    verdict = imagine("armchair.glb", Settings())        # the paper's protocol and values
    print(verdict.is_chair, verdict.functional_pose)
"""

from ._version import __version__
from .io import InputError, load_mesh
from .pipeline import imagine
from .settings import Settings, SettingsError
from .verdict import Verdict

__all__ = ["imagine", "Settings", "SettingsError", "Verdict", "InputError", "load_mesh", "__version__"]
