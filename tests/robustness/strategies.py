"""Hypothesis strategies of malformed input: OBJ files with one bad vertex line, JSON documents that are not
grasps or manifests, numbers a bounded option must refuse, output folders that cannot be created."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from .corpus import BOX_V, box_obj

BAD_TOKENS = st.one_of(
    st.sampled_from(["nan", "NaN", "inf", "-inf", "Infinity", "1e999", "-1e400", "abc", "0x", "1,5", "--1", "."]),
    st.text(alphabet="abcxyz!?#$%", min_size=1, max_size=6),
)


@st.composite
def obj_with_bad_vertex(draw) -> tuple[str, int]:
    """(OBJ text of the box with one coordinate of one vertex replaced by a bad token, its 1-based line)."""
    i = draw(st.integers(0, len(BOX_V) - 1))
    k = draw(st.integers(0, 2))
    coords = [f"{c:.6f}" for c in BOX_V[i]]
    coords[k] = draw(BAD_TOKENS)
    return box_obj({i: "v " + " ".join(coords)}), i + 1


JSON_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                         st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=8))
JSON_VALUES = st.recursive(JSON_SCALARS, lambda children: st.one_of(
    st.lists(children, max_size=4), st.dictionaries(st.text(max_size=8), children, max_size=4)), max_leaves=12)


@st.composite
def not_a_grasp(draw) -> object:
    """A JSON value that is not a grasp: arbitrary JSON, or a grasp with one field broken."""
    broken = draw(st.sampled_from(["any", "contacts", "closing", "gripper", "extra"]))
    if broken == "any":
        return draw(JSON_VALUES)
    g: dict[str, object] = {"gripper": "two_finger", "contacts": [[0.03, 0, 0], [-0.03, 0, 0]]}
    if broken == "contacts":
        g["contacts"] = draw(st.one_of(JSON_SCALARS, st.lists(st.lists(JSON_SCALARS, max_size=4), max_size=4)))
    elif broken == "closing":
        g["closing"] = draw(st.one_of(JSON_SCALARS, st.lists(st.lists(st.just(0.0), min_size=3, max_size=3),
                                                              min_size=2, max_size=2)))
    elif broken == "gripper":
        g["gripper"] = draw(st.one_of(st.none(), st.integers(), st.text(max_size=12).filter(
            lambda s: s not in ("two_finger", "three_finger"))))
    else:
        g[draw(st.text(min_size=1, max_size=8).filter(lambda s: s not in ("gripper", "contacts", "closing",
                                                                          "approach")))] = draw(JSON_SCALARS)
    return g


def not_a_manifest():
    """A JSON value that is not a list of {name: str, mesh: str} objects."""
    return JSON_VALUES.filter(lambda v: not (isinstance(v, list) and v and all(
        isinstance(e, dict) and isinstance(e.get("name"), str) and e.get("name") and isinstance(e.get("mesh"), str)
        and e.get("mesh") for e in v)))


def refused_number(lo_exclusive: float, hi_inclusive: float):
    """Text a float option bounded to (lo, hi] must refuse: not a number, non-finite, or out of range."""

    def refused(text: str) -> bool:
        try:
            v = float(text.strip())
        except ValueError:
            return True
        return not (math.isfinite(v) and lo_exclusive < v <= hi_inclusive)

    return st.one_of(
        st.text(max_size=10),
        st.floats().map(repr),
        st.floats(min_value=hi_inclusive, exclude_min=True, allow_infinity=True).map(repr),
        st.floats(max_value=lo_exclusive, allow_infinity=True).map(repr),
    ).filter(lambda t: "\x00" not in t and refused(t))


SEGMENTS = st.text(alphabet="abcdefgh_0123456789", min_size=1, max_size=8)
