"""Lattice geometry: packed integer cells, the six faces, and unit directions.

A cell ``(x, y, z)`` is packed into one non-negative ``int`` so that the hot path
(occupancy lookups, neighbour arithmetic) never allocates tuples:

    cell = (x + OFFSET) | (y + OFFSET) << BITS | z << 2 * BITS

Moving one unit along an axis is then a single integer addition of
``DELTA[face]``.  ``x`` and ``y`` must lie in ``[-OFFSET, OFFSET)`` and ``z`` in
``[0, 2**BITS)``; every scenario builder stays far inside that box.

Faces are numbered in a fixed global frame (modules never rotate, so every module
knows which of its faces points forward and which points up):

    0: +x   1: -x   2: +y   3: -y   4: +z   5: -z
"""

from __future__ import annotations

BITS = 20
OFFSET = 1 << (BITS - 1)
MASK = (1 << BITS) - 1
ZSTEP = 1 << (2 * BITS)  # the packed step of one unit up; cells below it have z == 0

PX, NX, PY, NY, PZ, NZ = range(6)
FACES = (PX, NX, PY, NY, PZ, NZ)
FACE_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")
VECTORS: tuple[tuple[int, int, int], ...] = (
    (1, 0, 0),
    (-1, 0, 0),
    (0, 1, 0),
    (0, -1, 0),
    (0, 0, 1),
    (0, 0, -1),
)
OPPOSITE = (NX, PX, NY, PY, NZ, PZ)
AXIS = (0, 0, 1, 1, 2, 2)
DELTA = (1, -1, 1 << BITS, -(1 << BITS), 1 << (2 * BITS), -(1 << (2 * BITS)))
UP = PZ
DOWN = NZ
HORIZONTAL = (PX, NX, PY, NY)

# For each face f, the four faces perpendicular to it.
PERPENDICULAR: tuple[tuple[int, ...], ...] = tuple(
    tuple(g for g in FACES if AXIS[g] != AXIS[f]) for f in FACES
)


def pack(x: int, y: int, z: int) -> int:
    """Pack a lattice cell into one integer."""
    return (x + OFFSET) | ((y + OFFSET) << BITS) | (z << (2 * BITS))


def unpack(cell: int) -> tuple[int, int, int]:
    """Unpack an integer cell into ``(x, y, z)``."""
    return (cell & MASK) - OFFSET, ((cell >> BITS) & MASK) - OFFSET, cell >> (2 * BITS)


def z_of(cell: int) -> int:
    """The height of a packed cell."""
    return cell >> (2 * BITS)


def x_of(cell: int) -> int:
    """The ``x`` coordinate of a packed cell."""
    return (cell & MASK) - OFFSET


def face_of_vector(v: tuple[int, int, int]) -> int:
    """The face pointing along unit vector ``v``; ``ValueError`` if it is not one."""
    try:
        return VECTORS.index(tuple(v))  # type: ignore[arg-type]
    except ValueError:
        raise ValueError(f"{v!r} is not a unit axis vector") from None


def face_between(a: int, b: int) -> int:
    """The face of cell ``a`` that touches the adjacent cell ``b``."""
    try:
        return DELTA.index(b - a)
    except ValueError:
        raise ValueError(f"cells {unpack(a)} and {unpack(b)} are not face-adjacent") from None
