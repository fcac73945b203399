"""Scenario builders: the start configurations of SPEC section 7.

A box of even sides on the ground at ``0 <= x < a``, ``0 <= y < b``,
``0 <= z < c``, with the roles of the paper's figure 3(c): tunnels along ``x``
with 2 x 2 cross-sections; in every slice, for even ``y`` and ``z``, the L-main
at ``(x, y, z)``, L-child-1 above it at ``(x, y, z + 1)``, L-child-2 beside it at
``(x, y + 1, z)`` and a free module in the path space ``(x, y + 1, z + 1)``.
The back slice has backend status, the front slice true-frontend status.
The builder tells no L-main anything of its neighbours: each senses them itself
when it starts (``orders.START``; docs/neighbours.md).
The Waterflow baseline starts from the same cells, every module part of the body.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..physics.lattice import PX, PY, PZ
from ..roles import orders as o
from ..roles.free import Free
from ..roles.lchild import LChild1, LChild2
from ..roles.lmain import LMain
from ..roles.waterflow import Waterflow
from ..runtime.actor import Role


@dataclass
class Layout:
    """Cells and roles of a start configuration (index = module id)."""

    cells: list[tuple[int, int, int]]
    roles: list[Role]

    @property
    def n(self) -> int:
        return len(self.cells)


def box(a: int, b: int, c: int) -> Layout:
    """A Robomotion box of ``a`` slices along ``x``, ``b`` wide and ``c`` high."""
    for name, v in (("length", a), ("width", b), ("height", c)):
        if v < 2 or v % 2:
            raise ValueError(f"box {name} must be an even number >= 2, got {v}")
    if a < 4:
        raise ValueError(
            f"box length must be at least 4 (a tunnel needs a back and a front), got {a}"
        )
    cells: list[tuple[int, int, int]] = []
    roles: list[Role] = []
    for x in range(a):
        status = o.BACKEND if x == 0 else o.TRUE_FRONT if x == a - 1 else o.MIDDLE
        for y in range(0, b, 2):
            for z in range(0, c, 2):
                cells.append((x, y, z))
                roles.append(LMain(PX, PY, PZ, status, o.START, initialized=True))
                cells.append((x, y, z + 1))
                roles.append(LChild1(status, PX, PY, PZ))
                cells.append((x, y + 1, z))
                roles.append(LChild2(status, PX, PY, PZ))
                cells.append((x, y + 1, z + 1))
                roles.append(Free())
    return Layout(cells, roles)


def cube(s: int) -> Layout:
    """A Robomotion cube of even side ``s >= 4``."""
    if s < 4 or s % 2:
        raise ValueError(f"cube side must be an even number >= 4, got {s}")
    return box(s, s, s)


def waterflow_box(a: int, b: int, c: int) -> Layout:
    """The Waterflow baseline's start: the same solid box, every module a body module
    of the surface flow (no tunnels, no roles to assign)."""
    shape = box(a, b, c)  # the same cells, in the same order, with the same checks
    return Layout(shape.cells, [Waterflow() for _ in shape.cells])


def waterflow_cube(s: int) -> Layout:
    """The Waterflow baseline's cube of even side ``s >= 4``."""
    if s < 4 or s % 2:
        raise ValueError(f"cube side must be an even number >= 4, got {s}")
    return waterflow_box(s, s, s)


LAYOUTS = {"robomotion": (cube, box), "waterflow": (waterflow_cube, waterflow_box)}
"""Per algorithm: the builders of its cube and of its box."""
