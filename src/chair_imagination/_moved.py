"""Old module names that keep working, with a DeprecationWarning, after a module moved."""

from __future__ import annotations

import importlib
import warnings


def alias(old: str, new: str, namespace: dict) -> None:
    """Fill the old module's ``namespace`` with the public and private names of ``new``."""
    warnings.warn(f"{old} moved to {new}; import it from there", DeprecationWarning, stacklevel=3)
    module = importlib.import_module(new)
    namespace.update({k: v for k, v in vars(module).items() if not k.startswith("__")})
    namespace["__all__"] = list(getattr(module, "__all__", []))
