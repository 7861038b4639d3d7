"""The physics world: one narrow interface, one implementation per engine.

Only this package imports a physics engine.  The stages (``stability``, ``sitting``) talk to a
:class:`World`, which owns exactly one engine instance (for pybullet: one client, passed
explicitly to every call; no global connection).  Frames and units: world z up, metres,
seconds, kilograms; object poses are the pose of the object's OBB frame with the position of its
centre of mass (the paper attaches the body frame to the COM).

Contact parameters are given as *effective pairwise* values (object against ground, agent
against anything); each engine maps them to its own combination rules.
"""

from __future__ import annotations

from .world import Contacts, World

__all__ = ["World", "WorldPool", "Contacts", "make_world", "ENGINES", "import_pybullet"]

ENGINES = ("pybullet", "mujoco")


def import_pybullet():
    """Import pybullet without its build-time banner on stderr (users read stderr for errors)."""
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    from .._proc import silence_fd

    with silence_fd(2):
        import pybullet
    return pybullet


class WorldPool:
    """Worlds kept between the objects that one long-lived worker process evaluates.

    While a pool is active in a process (:meth:`activate`; a Ray worker does this once),
    :func:`make_world` leases a world of the asked engine and settings from it, and ``close()``
    hands it back instead of releasing it; each world has one user at a time.  Between objects,
    :meth:`reclaim` frees what an object forgot to close, and every ``refresh_every`` objects the
    worlds are really released (a world keeps the model files of every object it has seen).
    """

    _active: "WorldPool | None" = None

    def __init__(self, refresh_every: int = 25, factory=None):
        self.factory = factory or _new_world
        self.free: dict[tuple, list] = {}
        self.leased: dict[int, tuple[tuple, World]] = {}
        self.refresh_every = max(1, int(refresh_every))
        self._objects = 0

    def activate(self) -> "WorldPool":
        WorldPool._active = self
        return self

    def deactivate(self) -> None:
        if WorldPool._active is self:
            WorldPool._active = None
        self.drain()

    def lease(self, *key) -> World:
        free = self.free.get(key)
        w = free.pop() if free else self.factory(*key)
        w._leased_from = self
        self.leased[id(w)] = (key, w)
        return w

    def _give_back(self, w: World) -> None:
        entry = self.leased.pop(id(w), None)
        if entry is not None:  # a second close of the same lease is a no-op
            self.free.setdefault(entry[0], []).append(w)

    def reclaim(self) -> None:
        """Between objects: worlds an object forgot to close are free again."""
        for key, w in list(self.leased.values()):
            self.free.setdefault(key, []).append(w)
        self.leased.clear()
        self._objects += 1
        if self._objects % self.refresh_every == 0:
            self.drain()

    def drain(self) -> None:
        """Really release every world; new ones are made on demand."""
        worlds = [w for ws in self.free.values() for w in ws] + [w for _, w in self.leased.values()]
        self.free, self.leased = {}, {}
        for w in worlds:
            w._leased_from = None
            try:
                w._release()
            except Exception:  # noqa: BLE001 - best effort
                pass


def make_world(engine: str = "pybullet", *, contact_margin_m: float = 0.0) -> World:
    """A world of the named engine ("pybullet" or "mujoco"): a new one, or one leased from the
    process's active :class:`WorldPool`.

    ``contact_margin_m``: MuJoCo reports agent contacts up to this distance (acting only when
    touching); pybullet's contact manifold already keeps points a little apart, so it is not
    used there.
    """
    pool = WorldPool._active
    if pool is not None:
        return pool.lease(engine, float(contact_margin_m))
    return _new_world(engine, float(contact_margin_m))


def _new_world(engine: str, contact_margin_m: float) -> World:
    if engine == "pybullet":
        from .bullet import BulletWorld

        return BulletWorld()
    if engine == "mujoco":
        from .mujoco import MujocoWorld  # optional extra

        return MujocoWorld(contact_margin_m=contact_margin_m)
    raise ValueError(f"unknown physics engine {engine!r} (choose from {', '.join(ENGINES)})")
