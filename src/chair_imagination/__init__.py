"""chair-imagination: is it a chair?  Imagine sitting on it.

A re-implementation of "Is That a Chair? Imagining Affordances Using Simulations of an
Articulated Human Body" (Wu, Misra, Chirikjian, ICRA 2020)::

    from chair_imagination import imagine, Settings
    verdict = imagine("armchair.glb")                    # the default preset, "fast"
    verdict = imagine("armchair.glb", Settings())        # the paper's protocol and values
    print(verdict.is_chair, verdict.functional_pose)
"""

__version__ = "0.1.0"

from .mesh import InputError, load_mesh  # noqa: E402
from .settings import Settings, SettingsError  # noqa: E402
from .verdict import Verdict  # noqa: E402
from .pipeline import imagine  # noqa: E402

__all__ = ["imagine", "Settings", "SettingsError", "Verdict", "InputError", "load_mesh", "__version__"]
