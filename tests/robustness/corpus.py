"""The corpus of malformed inputs: meshes, grasp files, manifests and output folders, each a recipe that
writes itself into a case folder and returns the command-line value to pass.

Every entry is something a user could plausibly hand the tools (a scan with a NaN vertex, a mesh in
millimetres, a grasp saved by another tool, a truncated manifest) or a known former crash (deep nesting,
`edge=1e-6`, `size=1e308`). Expected for every entry: exit 2, one `error:` line, nothing left behind.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

BOX_V = [(-0.03, -0.05, -0.03), (0.03, -0.05, -0.03), (0.03, 0.05, -0.03), (-0.03, 0.05, -0.03),
         (-0.03, -0.05, 0.03), (0.03, -0.05, 0.03), (0.03, 0.05, 0.03), (-0.03, 0.05, 0.03)]
BOX_F = [(1, 3, 2), (1, 4, 3), (5, 6, 7), (5, 7, 8), (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6),
         (3, 4, 8), (3, 8, 7), (4, 1, 5), (4, 5, 8)]


def box_obj(vertex_lines: dict[int, str] | None = None, extra: str = "", scale: float = 1.0) -> str:
    """A closed 6 x 10 x 6 cm box as OBJ text; `vertex_lines` replaces vertex i's line."""
    vertex_lines = vertex_lines or {}
    lines = [
        vertex_lines.get(i, f"v {x * scale:.6f} {y * scale:.6f} {z * scale:.6f}") for i, (x, y, z) in enumerate(BOX_V)
    ]
    lines += [f"f {a} {b} {c}" for a, b, c in BOX_F]
    return "\n".join(lines) + "\n" + extra


def box_lines(sx: float, sy: float, sz: float, offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> str:
    """A closed box sx x sy x sz metres centred at `offset`, as OBJ text."""
    half = (sx / 0.06, sy / 0.1, sz / 0.06)
    lines = {i: "v " + " ".join(f"{c * k + o:.7f}" for c, k, o in zip(v, half, offset)) for i, v in enumerate(BOX_V)}
    return box_obj(lines)


def _file(name: str, content: str | bytes) -> Callable[[Path], str]:
    def make(tmp: Path) -> str:
        p = tmp / name
        p.write_bytes(content if isinstance(content, bytes) else content.encode())
        return str(p)

    return make


def _value(v: str) -> Callable[[Path], str]:
    return lambda tmp: v


def _dir_named(name: str) -> Callable[[Path], str]:
    def make(tmp: Path) -> str:
        (tmp / name).mkdir()
        return str(tmp / name)

    return make


GARBAGE = bytes(range(256)) * 4

#: --object values: (id, recipe). Each must be refused with one error line.
MESHES: list[tuple[str, Callable[[Path], str]]] = [
    ("obj-nan-vertex", _file("nan.obj", box_obj({3: "v nan 0.05 -0.03"}))),
    ("obj-inf-vertex", _file("inf.obj", box_obj({0: "v -0.03 inf -0.03"}))),
    ("obj-minus-inf", _file("minf.obj", box_obj({5: "v 0.03 -0.05 -inf"}))),
    ("obj-overflow-1e999", _file("big.obj", box_obj({2: "v 1e999 0.05 -0.03"}))),
    ("obj-garbage-token", _file("tok.obj", box_obj({1: "v 0.03 abc -0.03"}))),
    ("obj-two-coordinates", _file("two.obj", box_obj({4: "v -0.03 -0.05"}))),
    ("obj-face-out-of-range", _file("oor.obj", box_obj(extra="f 1 2 99\n"))),
    ("obj-face-index-zero", _file("zero.obj", box_obj(extra="f 0 1 2\n"))),
    ("obj-face-not-integer", _file("fx.obj", box_obj(extra="f 1 two 3\n"))),
    ("obj-empty", _file("empty.obj", "")),
    ("obj-only-comments", _file("comments.obj", "# nothing here\n")),
    ("obj-binary-garbage", _file("garbage.obj", GARBAGE)),
    ("stl-binary-garbage", _file("garbage.stl", GARBAGE)),
    ("stl-text-garbage", _file("text.stl", "solid x\nthis is not an stl\n")),
    ("ply-garbage", _file("garbage.ply", "ply\nformat nonsense\n")),
    ("off-garbage", _file("garbage.off", "OFF\n3 1\n0 0\n")),
    ("obj-open-surface", _file("open.obj", "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n")),
    ("obj-flat", _file("flat.obj", box_obj(scale=1.0).replace("-0.030000\n", "0.000000\n")
                       .replace(" 0.030000\n", " 0.000000\n"))),
    ("obj-millimetres", _file("mm.obj", box_obj(scale=1000.0))),
    ("obj-micrometres", _file("um.obj", box_obj(scale=1e-3))),
    ("unsupported-suffix", _file("box.xyz", box_obj())),
    ("missing-file", _value("no_such_mesh.obj")),
    ("directory-as-mesh", _dir_named("folder.obj")),
    ("obj-not-utf8", _file("latin.obj", box_obj().encode() + b"# \xff\xfe\n")),
    ("empty-source", _value("")),
    ("builtin-edge-1e-6", _value("builtin:box?edge=1e-6")),
    ("builtin-size-1e308", _value("builtin:box?size=1e308")),
    ("builtin-size-1000", _value("builtin:box?size=1000,1000,1000&edge=1e-6")),
    ("builtin-size-zero", _value("builtin:box?size=0,0.1,0.06")),
    ("builtin-size-nan", _value("builtin:box?size=nan")),
    ("builtin-size-two-values", _value("builtin:box?size=0.1,0.1")),
    ("builtin-edge-inf", _value("builtin:sphere?edge=inf")),
    ("builtin-unknown-parameter", _value("builtin:box?colour=red")),
    ("builtin-unknown-kind", _value("builtin:teapot")),
    ("builtin-banana-radius-over-bend", _value("builtin:banana?radius=0.2&bend=0.1")),
    ("builtin-superquadric-exponent", _value("builtin:superquadric?e1=0.001")),
    ("builtin-cylinder-huge", _value("builtin:cylinder?radius=1.5&height=1.9")),
    ("pybullet-data-unknown", _value("pybullet_data:teapot")),
    ("pybullet-data-random-1000", _value("pybullet_data:random/1000")),
    ("objects-without-directory", _value("objects:banana")),
    ("needle-0.1mm", _file("needle.obj", box_lines(0.0001, 0.1, 0.0001))),
    ("vertices-50m-away", _file("far.obj", box_lines(0.06, 0.1, 0.06, offset=(50.0, 0.0, 0.0)))),
]


def _json(name: str, data: object) -> Callable[[Path], str]:
    return _file(name, json.dumps(data))


def deep(n: int = 100_000) -> str:
    return "[" * n + "]" * n


G2 = {"gripper": "two_finger", "contacts": [[0.03, 0, 0], [-0.03, 0, 0]]}

#: --grasp values.
GRASPS: list[tuple[str, Callable[[Path], str]]] = [
    ("deeply-nested", _file("deep.json", deep())),
    ("deeply-nested-object", _file("deepo.json", '{"a":' * 50_000 + "1" + "}" * 50_000)),
    ("not-json", _file("bad.json", "{gripper: two_finger")),
    ("empty-file", _file("empty.json", "")),
    ("binary", _file("bin.json", GARBAGE)),
    ("null", _json("null.json", None)),
    ("list", _json("list.json", [1, 2, 3])),
    ("string", _json("str.json", "two_finger")),
    ("missing-contacts", _json("nocontacts.json", {"gripper": "two_finger"})),
    ("one-contact", _json("one.json", {"gripper": "two_finger", "contacts": [[0.03, 0, 0]]})),
    ("nan-contact", _file("nan.json", '{"gripper": "two_finger", "contacts": [[NaN, 0, 0], [-0.03, 0, 0]]}')),
    ("infinite-contact", _file("inf.json", '{"gripper": "two_finger", "contacts": [[Infinity, 0, 0], [-0.03, 0, 0]]}')),
    ("contact-strings", _json("strs.json", {"gripper": "two_finger", "contacts": [["a", 0, 0], [-0.03, 0, 0]]})),
    ("contact-two-coordinates", _json("c2.json", {"gripper": "two_finger", "contacts": [[0.03, 0], [-0.03, 0]]})),
    ("zero-closing", _json("zc.json", {**G2, "closing": [[0, 0, 0], [1, 0, 0]]})),
    ("nan-approach", _file("na.json", json.dumps(G2)[:-1] + ', "approach": [NaN, 0, -1]}')),
    ("coincident-contacts", _json("same.json", {"gripper": "two_finger", "contacts": [[0.03, 0, 0], [0.03, 0, 0]]})),
    ("closing-same-way", _json("sameway.json", {**G2, "closing": [[1, 0, 0], [1, 0, 0]]})),
    ("closing-points-away", _json("away.json", {**G2, "closing": [[1, 0, 0], [-1, 0, 0]]})),
    ("line-misses-object", _json("miss.json", {"gripper": "two_finger",
                                               "contacts": [[0.03, 0.5, 0], [-0.03, 0.5, 0]]})),
    ("huge-coordinates", _json("huge.json", {"gripper": "two_finger", "contacts": [[1e300, 0, 0], [-1e300, 0, 0]]})),
    ("contacts-1e308", _json("e308.json", {"gripper": "two_finger", "contacts": [[1e308, 0, 0], [-1e308, 0, 0]],
                                           "closing": [[-1, 0, 0], [1, 0, 0]]})),
    ("contact-11m-away", _json("far.json", {"gripper": "two_finger", "contacts": [[11.0, 0, 0], [-0.03, 0, 0]],
                                            "closing": [[-1, 0, 0], [1, 0, 0]]})),
    ("unknown-key", _json("key.json", {**G2, "force": 50})),
    ("unknown-gripper", _json("five.json", {**G2, "gripper": "five_finger"})),
    ("three-contacts-two-finger", _json("three.json", {"gripper": "two_finger",
                                                       "contacts": [[0.03, 0, 0], [-0.03, 0, 0], [0, 0.05, 0]]})),
    ("missing-file", _value("no_such_grasp.json")),
    ("directory", _dir_named("grasp_dir")),
]

GOOD_ENTRY = {"name": "box", "mesh": "box/mesh.obj"}


def _manifest(content: str | bytes | None, with_mesh: bool = True, mesh_text: str | None = None
              ) -> Callable[[Path], str]:
    def make(tmp: Path) -> str:
        root = tmp / "objects"
        (root / "box").mkdir(parents=True)
        if with_mesh:
            (root / "box" / "mesh.obj").write_text(mesh_text if mesh_text is not None else box_obj())
        if content is not None:
            (root / "MANIFEST.json").write_bytes(content if isinstance(content, bytes) else content.encode())
        return str(root)

    return make


#: --objects-dir folders (used with --object objects:box).
MANIFESTS: list[tuple[str, Callable[[Path], str]]] = [
    ("no-manifest", _manifest(None)),
    ("dict", _manifest(json.dumps({"box": GOOD_ENTRY}))),
    ("null", _manifest("null")),
    ("list-of-strings", _manifest(json.dumps(["box"]))),
    ("entry-without-name", _manifest(json.dumps([{"mesh": "box/mesh.obj"}]))),
    ("entry-without-mesh", _manifest(json.dumps([{"name": "box"}]))),
    ("name-not-a-string", _manifest(json.dumps([{"name": 7, "mesh": "box/mesh.obj"}]))),
    ("empty-name", _manifest(json.dumps([{"name": "", "mesh": "box/mesh.obj"}]))),
    ("duplicate-names", _manifest(json.dumps([GOOD_ENTRY, GOOD_ENTRY]))),
    ("mesh-outside-folder", _manifest(json.dumps([{"name": "box", "mesh": "../box.obj"}]))),
    ("mesh-missing", _manifest(json.dumps([GOOD_ENTRY]), with_mesh=False)),
    ("mesh-with-nan", _manifest(json.dumps([GOOD_ENTRY]), mesh_text=box_obj({2: "v nan 0 0"}))),
    ("object-not-listed", _manifest(json.dumps([]))),
    ("not-json", _manifest("[{name: box}")),
    ("deeply-nested", _manifest(deep())),
    ("binary", _manifest(GARBAGE)),
]


def _under_file(tmp: Path) -> str:
    (tmp / "afile").write_text("x")
    return str(tmp / "afile" / "out")


def _existing_file(tmp: Path) -> str:
    (tmp / "taken").write_text("x")
    return str(tmp / "taken")


#: Output folders that cannot be written.
OUT_DIRS: list[tuple[str, Callable[[Path], str]]] = [
    ("empty-string", _value("")),
    ("blank", _value("   ")),
    ("existing-file", _existing_file),
    ("under-a-file", _under_file),
    ("read-only-filesystem", _value("/proc/advgrasp_out")),
]


def garbage_file(tmp: Path) -> str:
    p = tmp / "garbage.bin"
    p.write_bytes(GARBAGE)
    return str(p)


def _a_directory(tmp: Path) -> str:
    (tmp / "adir").mkdir()
    return str(tmp / "adir")


#: Output files that cannot be written.
OUT_FILES: list[tuple[str, Callable[[Path], str]]] = [
    ("empty-string", _value("")),
    ("a-directory", _a_directory),
    ("under-a-file", _under_file),
    ("read-only-filesystem", _value("/proc/advgrasp_out.txt")),
]
