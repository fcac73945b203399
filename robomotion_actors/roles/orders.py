"""The vocabulary the Robomotion roles share: L-group statuses, the orders an
L-group module gives a free module, and the geometry of an L-group in its frame.

An L-group's frame is three faces: ``fwd`` (the movement direction), ``side``
(from the L-main to its horizontal L-child) and ``up``.  In the cross-section of
the tunnel, the L-main is at the corner, L-child-1 above it (``up``), L-child-2
beside it (``side``), and the path space diagonal to the L-main, beside both
L-children.  Behind a backend L-group, the modules are routed behind L-child-2,
then behind the L-main, then behind L-child-1, then behind the path space, from
where they enter the tunnel (paper, Algorithm 5 and Proposition 4).
"""

from __future__ import annotations

from protocols.messages import Kind

from ..physics.lattice import OPPOSITE

# What an L-group knows of its place in the tunnel (sent to the L-children).
MIDDLE, ALT_FRONT, TRUE_FRONT, BACKEND, BACKEND_CLEAR = range(5)
# An L-child-1 whose L-group is asked to become HEADLESS (a turn): its path module holds.
TURN_HOLD = 5
STATUS_NAMES = (
    "middle", "alt-frontend", "true-frontend", "backend", "backend-clear", "turn-hold",
)  # fmt: skip

# Orders for free modules (the first int of a MOVE-DIRECTION body).
NONE = 0
FORWARD = 1  # middle of a tunnel: fill an empty L-child place if any, else move forward
PUSH_ME = 2  # path space of the true-frontend: ask the module behind to push, then AHEAD
AHEAD = 3  # just pushed out of the front: move in front of an L-child
WAIT_PULL = 4  # path space of a backend: wait for a module behind, then pull it forward
FORWARD_PULL = 5  # path space of a cleared backend: move forward, pulling any module behind
GOTO = 6  # one step along the given face
GOTO_ENTER = 7  # one step along the given face, then ENTER
ENTER = 8  # behind the path space: slide into the tunnel (or be pulled in)
HOLD = 9  # path space behind a turning front: stay, push nobody (a turn junction is forming)
# FORWARD with ``face`` = NOT_INTO + f: not into an empty L-child place along ``f`` (a turn's
# corner module that slid in alone, until its next order: roles/turn.py).
NOT_INTO = 8
ORDER_NAMES = (
    "none", "forward", "push-me", "ahead", "wait-pull", "forward-pull", "goto", "goto-enter",
    "enter", "hold",
)

# L-child kinds (INIT-LCHILD bodies).
LCHILD1, LCHILD2 = 1, 2
LCHILD_TEMP = 3  # the PULLER's temporary L-child of a turn junction (roles/turn.py)
NOT_A_CHILD = 2  # the answer to READY-TO-DIS from a free module in an L-child place

# L-main flags: neighbours that exist, and what they have told it.  Where each of the four
# comes from (sensed, reported by an L-child, told by that neighbour): docs/neighbours.md.
HAS_ABOVE, HAS_BELOW, HAS_LEFT, HAS_RIGHT = 1, 2, 4, 8
DIS_UP, DIS_SIDE, ASM_BELOW, ASM_LEFT = 16, 32, 64, 128
ASM_TOLD = 256  # a front L-main told above and right that its column is complete
RECHECK = 512  # a backend made by a reversal: checks behind it twice (stragglers may land late)
JUNCTION_G = 1024  # the old frame's L-group G of a turn junction (roles/turn.py)
NEIGHBOURS = HAS_ABOVE | HAS_BELOW | HAS_LEFT | HAS_RIGHT
# (Bits 11 to 27 and 31 to 56 are roles/turn.py's.)
LEFT_TOLD = 1 << 28  # ASM-READY came from the left neighbour at this slice (or, at the start, a
# module touches the left face): what INIT-LMAIN hands on as HAS_LEFT
START_UP, START_SIDE = 1 << 29, 1 << 30  # an L-main of the start box: its L-child-1's (-2's)
# report of what touches it outward, not yet in
START = START_UP | START_SIDE

MOVE_DIRECTION = int(Kind.MOVE_DIRECTION)
PUSH_REQUEST = int(Kind.PUSH_ME)
INIT_LMAIN = int(Kind.INIT_LMAIN)
INIT_LCHILD = int(Kind.INIT_LCHILD)
STOP_BEING_FRONTEND = int(Kind.STOP_BEING_FRONTEND)
BECOME_BACKEND = int(Kind.BECOME_BACKEND)
BECOME_FREE = int(Kind.BECOME_FREE)
READY_TO_DIS = int(Kind.READY_TO_DIS)
DIS_READY = int(Kind.DIS_READY)
ASM_READY = int(Kind.ASM_READY)
BACK_CLEAR = int(Kind.BACK_CLEAR)
REVERSE_DIRECTION = int(Kind.REVERSE_DIRECTION)
ACK_REVERSE_DIRECTION = int(Kind.ACK_REVERSE_DIRECTION)
CHANGE_DIRECTION = int(Kind.CHANGE_DIRECTION)
ACK_CHANGE_DIRECTION = int(Kind.ACK_CHANGE_DIRECTION)
BECOME_HEADLESS = int(Kind.BECOME_HEADLESS)
JUNCTION = int(Kind.JUNCTION)

# CHANGE-DIRECTION bodies: (count, turn); the turn seen facing ``fwd`` with ``up`` up.
LEFT, RIGHT = 1, -1

# Questions between L-groups: their body ends with the asker's count of reversals,
# and only an L-main with the same count answers.
BETWEEN_GROUPS = frozenset({STOP_BEING_FRONTEND, BECOME_BACKEND, DIS_READY, ASM_READY})

# The face on which the external controller's broadcasts arrive (not one of the six).
CONTROLLER_FACE = 6


def initial_flags(neighbours: int) -> int:
    """The readiness flags an L-group starts with: a check against a neighbour
    that does not exist is already satisfied."""
    flags = neighbours & NEIGHBOURS
    if not flags & HAS_ABOVE:
        flags |= DIS_UP
    if not flags & HAS_RIGHT:
        flags |= DIS_SIDE
    if not flags & HAS_BELOW:
        flags |= ASM_BELOW
    if not flags & HAS_LEFT:
        flags |= ASM_LEFT
    return flags


def order(code: int, fwd: int, side: int, up: int, face: int = 0, rev: int = 0) -> tuple[int, ...]:
    """A MOVE-DIRECTION body; ``rev``: the count of reversals of the L-group that gives it (a
    free module never takes an order older than the one it has)."""
    return (code, fwd, side, up, face, rev)


def back(fwd: int) -> int:
    return OPPOSITE[fwd]
