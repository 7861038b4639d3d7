"""Reading meshes: any supported file to one metric, validated triangle mesh, or a clear error
(:class:`InputError`, naming the file and the problem)."""

from .load import (MAX_FACES, MAX_FILE_BYTES, SUPPORTED_SUFFIXES, UNITS_M, InputError, as_single_mesh, load_mesh,
                   validate_mesh)

__all__ = ["InputError", "load_mesh", "validate_mesh", "as_single_mesh", "UNITS_M", "SUPPORTED_SUFFIXES",
           "MAX_FILE_BYTES", "MAX_FACES"]
