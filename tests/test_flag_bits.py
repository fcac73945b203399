"""The bit fields that the roles pack into one int (an L-main's ``flags``, an L-child's
``relaying``) never share a bit: each field is read and written on its own, so two fields on one
bit corrupt each other whenever one L-group holds both (an inner junction row's "no tunnel to
its left yet" once shared bit 20 with a J_SIDE prep's state)."""

from __future__ import annotations

import pytest

from robomotion_actors.roles import orders as o
from robomotion_actors.roles import turn as t


def _single(bit: int) -> tuple[int, int]:
    assert bit and bit & (bit - 1) == 0, f"{bit:#x} is not one bit"
    return bit.bit_length() - 1, 1


L_MAIN_FLAGS = {
    "HAS_ABOVE": _single(o.HAS_ABOVE),
    "HAS_BELOW": _single(o.HAS_BELOW),
    "HAS_LEFT": _single(o.HAS_LEFT),
    "HAS_RIGHT": _single(o.HAS_RIGHT),
    "DIS_UP": _single(o.DIS_UP),
    "DIS_SIDE": _single(o.DIS_SIDE),
    "ASM_BELOW": _single(o.ASM_BELOW),
    "ASM_LEFT": _single(o.ASM_LEFT),
    "ASM_TOLD": _single(o.ASM_TOLD),
    "RECHECK": _single(o.RECHECK),
    "JUNCTION_G": _single(o.JUNCTION_G),
    "LEFT_TOLD": _single(o.LEFT_TOLD),
    "START_UP": _single(o.START_UP),
    "START_SIDE": _single(o.START_SIDE),
    "_SIDE_K": (t._SIDE_K, 2),
    "_SIDE_ASK": (t._SIDE_ASK, 2),
    "_SIDE_WAIT": _single(t._SIDE_WAIT),
    "_GONE": _single(t._GONE),
    "_SIDE_INNER": _single(t._SIDE_INNER),
    "_GONE_K": (t._GONE_K, 2),
    "_LEFT_LATER": _single(t._LEFT_LATER),
    "_PREP": (t._PREP, 2),
    "_PREP_KEY": (t._PREP_KEY, 2),
    "_TENT": (t._TENT, 2),
    "_SQ": (t._SQ, 2),
    "_GPA": (t._GPA, 2),
    "_GPL": (t._GPL, 2),
    "_GPL_FACE": _single(t._GPL_FACE),
    "_LUP": (t._LUP, 2),
    "_GTENT": (t._GTENT, t._GK_BITS.bit_length()),
    "_GPA_KEY": (t._GPA_KEY, t._GK_BITS.bit_length()),
}

L_CHILD_RELAYING = {
    "DIS-READY count": (0, 16),
    "ASM-READY count": (16, 16),
    "_LEVEL_SHIFT": (t._LEVEL_SHIFT, 2),
    "_SIDE_OUT": (t._SIDE_OUT, 2),
    "_SIDE_IN": (t._SIDE_IN, 2),
    "_LPREP_SHIFT": (t._LPREP_SHIFT, 2),
    "_PREP_OUT": (t._PREP_OUT, 2),
    "_PREP_IN": (t._PREP_IN, 2),
    "_GP_OUT": (t._GP_OUT, 2),
    "_GP_IN": (t._GP_IN, 2),
}


@pytest.mark.parametrize("fields", [L_MAIN_FLAGS, L_CHILD_RELAYING], ids=["lmain", "lchild"])
def test_no_two_fields_share_a_bit(fields: dict[str, tuple[int, int]]) -> None:
    owner: dict[int, str] = {}
    for name, (low, width) in fields.items():
        for bit in range(low, low + width):
            assert bit not in owner, f"{name} and {owner[bit]} share bit {bit}"
            owner[bit] = name
    assert max(owner) < 63  # (a signed 64-bit int holds them all)


def test_the_wire_copy_of_left_later_fits_a_32_bit_int_and_is_read_back() -> None:
    """J_ROW1 carries "nobody to the left yet" in its neighbour int, which goes on the wire as a
    32-bit int; the PULLER made from it takes it into its own flags."""
    assert t._LEFT_LATER_WIRE < 1 << 31
    assert not t._LEFT_LATER_WIRE & (o.NEIGHBOURS | t._SIDE_WAIT)
    up, nfwd, nside = 4, 1, 2
    p = t.Puller(0, 2, up, 0, 1, nfwd, nside, nb=t._LEFT_LATER_WIRE | t._SIDE_WAIT)
    assert p.flags & t._LEFT_LATER and p.flags & t._SIDE_WAIT
    assert t._side_state(p, t._PREP) == 0
    q = t.Puller(0, 2, up, 0, 1, nfwd, nside, nb=t._SIDE_WAIT)
    assert not q.flags & t._LEFT_LATER
