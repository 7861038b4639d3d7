"""Procedural furniture generator for benchmarking the chair classifier.

Builds labelled, multi-part triangle meshes of chairs, chair-like hard
negatives and everyday non-chair objects, and writes them as a dataset of
mesh files plus a ``labels.csv``.

Frames and units
----------------
All lengths are metres.  Every object is first built in its *canonical frame*:

* ``+z`` is up and the object stands in its normal use pose on the floor
  plane ``z = 0`` (its lowest vertex is exactly at ``z = 0``);
* the axis-aligned bounding box is centred on the origin in ``x`` and ``y``;
* ``x`` is the object's width (left-right) and ``y`` its depth.  For seats,
  the side a person sits down from (the "front") faces ``-y`` and the
  backrest is at ``+y``.

:func:`generate_dataset` then applies a uniformly random rotation
``R_file_from_canonical`` to each mesh before writing it, so that
``v_file = R_file_from_canonical @ v_canonical``.  The CSV records the world
up direction expressed in file coordinates, ``u = R_file_from_canonical @
[0, 0, 1]``; rotating the file by ``R_file_from_canonical^-1`` puts ``u``
back on ``+z``.

Meshes are concatenations of overlapping primitive parts (boxes, cylinders,
tori, surfaces of revolution).  They are deliberately *not* boolean-unioned
and therefore not watertight, like most real CAD/web meshes.

Triangle soup
-------------
Real exported furniture (SketchUp, 3ds, Blender, game and web assets) is
messier still: hundreds to thousands of disconnected, open, overlapping
pieces.  :func:`soupify` rewrites any object that way (``make_object(kind,
rng, soup="heavy")``, ``generate_dataset(..., soup="heavy",
soup_fraction=0.5)``, ``chair-imagination synth OUT --soup heavy``): parts cut
into open face groups and tiles, hidden faces and undersides deleted, small
gaps, duplicated shells (0-2 mm apart, some reversed), piping, trims,
buttons and screws, and a face count raised by subdivision (``mild``:
6 000-15 000 faces in tens to hundreds of pieces; ``heavy``: 40 000-85 000
faces in hundreds to thousands of pieces; under a second per object).  The
label, the bounding box (within 2 mm) and the surfaces seen from above and
from the front (the seat, the backrest) stay.  Soup datasets add a ``soup``
column to ``labels.csv``; the default (no soup) writes exactly the files of
earlier versions.

Modules: :mod:`.primitives` (geometry helpers), :mod:`.chairs` and :mod:`.non_chairs` (the
builders), :mod:`.kinds` (the one registry: label, seat kind, category and builder of each
kind), :mod:`.soup`, :mod:`.dataset` (objects and labelled sets).
"""

from .dataset import (CSV_COLUMNS, SOUP_COLUMN, SUPPORTED_FORMATS, _export_bytes,  # noqa: F401 - tests
                      generate_dataset, make_object, make_parts)
from .kinds import CHAIR_STYLES, KINDS, NON_CHAIR_CLASSES, Kind
from .soup import SOUP_LEVEL_NAMES, SOUP_LEVELS, Soup, soupify

__all__ = [
    "CHAIR_STYLES",
    "NON_CHAIR_CLASSES",
    "KINDS",
    "Kind",
    "CSV_COLUMNS",
    "SUPPORTED_FORMATS",
    "SOUP_COLUMN",
    "SOUP_LEVELS",
    "SOUP_LEVEL_NAMES",
    "Soup",
    "make_parts",
    "make_object",
    "soupify",
    "generate_dataset",
]
