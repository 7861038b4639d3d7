"""The one registry of the generator's kinds: each with its label, seat kind, category and
builder.  Chairs first, then non-chairs (hard negatives last); the order is the order datasets
draw kinds in, so it is part of what makes a seeded dataset reproducible."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import chairs, non_chairs
from .primitives import Built


@dataclass(frozen=True)
class Kind:
    """One kind of object the generator builds."""

    name: str
    label: str        # "chair" | "non_chair"
    seat_kind: str    # "back" | "backless" | "none"
    category: str     # as in labels.csv
    build: Callable[[np.random.Generator], Built]


_ALL = (
    Kind("four_legged", "chair", "back", "chair", chairs._build_four_legged),
    Kind("armchair", "chair", "back", "armchair", chairs._build_armchair),
    Kind("office_chair", "chair", "back", "office_chair", chairs._build_office_chair),
    Kind("cantilever", "chair", "back", "chair", chairs._build_cantilever),
    Kind("sofa", "chair", "back", "sofa", chairs._build_sofa),
    Kind("bench_with_back", "chair", "back", "bench", chairs._build_bench_with_back),
    Kind("bar_chair", "chair", "back", "bar_chair", chairs._build_bar_chair),
    Kind("table", "non_chair", "none", "table", non_chairs._build_table),
    Kind("desk", "non_chair", "none", "desk", non_chairs._build_desk),
    Kind("coffee_table", "non_chair", "none", "coffee_table", non_chairs._build_coffee_table),
    Kind("bed", "non_chair", "none", "bed", non_chairs._build_bed),
    Kind("bathtub", "non_chair", "none", "bathtub", non_chairs._build_bathtub),
    Kind("cup", "non_chair", "none", "cup", non_chairs._build_cup),
    Kind("bowl", "non_chair", "none", "bowl", non_chairs._build_bowl),
    Kind("bottle", "non_chair", "none", "bottle", non_chairs._build_bottle),
    Kind("bookcase", "non_chair", "none", "bookcase", non_chairs._build_bookcase),
    Kind("cabinet", "non_chair", "none", "cabinet", non_chairs._build_cabinet),
    Kind("tv_stand", "non_chair", "none", "tv_stand", non_chairs._build_tv_stand),
    Kind("floor_lamp", "non_chair", "none", "floor_lamp", non_chairs._build_floor_lamp),
    Kind("monitor", "non_chair", "none", "monitor", non_chairs._build_monitor),
    Kind("box", "non_chair", "none", "box", non_chairs._build_box),
    Kind("stool", "non_chair", "backless", "stool", non_chairs._build_stool),
    Kind("backless_bench", "non_chair", "backless", "backless_bench", non_chairs._build_backless_bench),
    Kind("chair_no_seat", "non_chair", "none", "chair_like", chairs._build_chair_no_seat),
    Kind("chair_two_legs", "non_chair", "none", "chair_like", chairs._build_chair_two_legs),
    Kind("chair_too_high", "non_chair", "none", "chair_like", chairs._build_chair_too_high),
    Kind("chair_too_small", "non_chair", "none", "chair_like", chairs._build_chair_too_small),
)

#: name -> :class:`Kind`, in drawing order.
KINDS: dict[str, Kind] = {k.name: k for k in _ALL}
#: The chair styles and the non-chair classes (hard negatives last), in drawing order.
CHAIR_STYLES: tuple[str, ...] = tuple(k.name for k in _ALL if k.label == "chair")
NON_CHAIR_CLASSES: tuple[str, ...] = tuple(k.name for k in _ALL if k.label == "non_chair")
