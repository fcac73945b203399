"""The move rules of the sliding-cube model (SPEC section 2), on packed cells.

``legality`` answers one question: may the module in cell ``c`` make this move
now?  It returns ``None`` for yes, or the reason for no.  It reads occupancy
only; the authority adds the per-step and reservation rules on top.
"""

from __future__ import annotations

from collections.abc import Mapping

from .lattice import AXIS, DELTA, NZ, PERPENDICULAR, ZSTEP, z_of

SLIDE, PUSH, PULL, CONVEX = "slide", "push", "pull", "convex"
KINDS = (SLIDE, PUSH, PULL, CONVEX)

# Reasons a move is denied.
OCCUPIED = "occupied"
NO_SURFACE = "no surface"
BELOW_GROUND = "below ground"
NOTHING_TO_PUSH = "nothing to push"
NOTHING_TO_PULL = "nothing to pull"
PUSH_BLOCKED = "push target occupied"
NOT_PERPENDICULAR = "convex faces not perpendicular"
NO_PIVOT = "no pivot module"
CORNER_BLOCKED = "convex corner blocked"
CONVEX_DISABLED = "convex transitions disabled"
UNKNOWN_KIND = "unknown move kind"


def has_surface(occ: Mapping[int, int], c: int, d: int) -> bool:
    """True if the module in ``c`` has a flat surface to slide along face ``d``:
    two modules at ``c + e`` and ``c + d + e`` for some ``e`` perpendicular to
    ``d``, or the ground under it (``e = -z`` at ``z = 0``)."""
    step = DELTA[d]
    for e in PERPENDICULAR[d]:
        de = DELTA[e]
        if c + de in occ and c + step + de in occ:
            return True
        if e == NZ and c < ZSTEP:  # z == 0: the ground is the surface
            return True
    return False


def legality(
    occ: Mapping[int, int], c: int, d: int, kind: str, b: int | None = None
) -> str | None:
    """Why the module at ``c`` may not move along face ``d`` with ``kind`` now, or
    ``None`` if it may.  For ``"convex"``, ``d`` is the face ``a`` of the pivot and
    ``b`` the face to turn towards."""
    step = DELTA[d]
    target = c + step
    if kind == CONVEX:
        if b is None or AXIS[b] == AXIS[d]:
            return NOT_PERPENDICULAR
        z = z_of(c)
        if z + _dz(b) < 0 or z + _dz(d) + _dz(b) < 0:
            return BELOW_GROUND
        if target not in occ:
            return NO_PIVOT
        if c + DELTA[b] in occ:
            return CORNER_BLOCKED
        if target + DELTA[b] in occ:
            return OCCUPIED
        return None
    if z_of(c) + _dz(d) < 0:
        return BELOW_GROUND
    if kind == SLIDE:
        if target in occ:
            return OCCUPIED
    elif kind == PUSH:
        if target not in occ:
            return NOTHING_TO_PUSH
        if z_of(c) + 2 * _dz(d) < 0:
            return BELOW_GROUND
        if target + step in occ:
            return PUSH_BLOCKED
    elif kind == PULL:
        if target in occ:
            return OCCUPIED
        if c - step not in occ:
            return NOTHING_TO_PULL
    else:
        return UNKNOWN_KIND
    if not has_surface(occ, c, d):
        return NO_SURFACE
    return None


def _dz(face: int) -> int:
    return 1 if face == 4 else (-1 if face == 5 else 0)
