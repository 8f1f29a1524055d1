"""Every bad input of the suite, in one list (``BAD``): test_validate runs each through
``softgrasp validate`` and ``softgrasp score``, test_schema through the JSON Schema.

The cases come from the tables of test_config, test_cli and test_gripper (imported, not
copied) and from the faults only a candidate's gripper shows. Each writes its files into a
folder that holds ``obj.ply`` and ``box.stl`` (a 60 x 40 x 100 mm box about the origin) and
``broken.ply`` (not a mesh); the candidate file is ``input.yaml``.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import yaml

import test_cli
import test_config as tc
import test_gripper
import test_urdf

INPUT = "input.yaml"


@dataclass(frozen=True)
class Bad:
    """A bad input.

    Attributes
    ----------
    name : str
    build : callable
        ``build(folder)`` writes the candidate file ``input.yaml`` (and what it names).
    faulty : str
        The file whose text is at fault, relative to the folder.
    beyond_schema : str or None
        Why a JSON Schema of that file cannot see the fault; None when it can.
    """

    name: str
    build: Callable[[Path], None]
    faulty: str = INPUT
    beyond_schema: str | None = None


def _text(text: str, files: dict | None = None) -> Callable[[Path], None]:
    def build(folder: Path) -> None:
        for name, content in (files or {}).items():
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            (folder / name).write_text(content)
        (folder / INPUT).write_text(text)
    return build


def _bytes(data: bytes) -> Callable[[Path], None]:
    return lambda folder: (folder / INPUT).write_bytes(data)


JAW = {"grippers/jaw.yaml": tc.GRIPPER_FILE}
POSE_HEADER = tc.HEADER.replace("gripper: {pad: {rectangle: [0.02, 0.03]}}",
                                "gripper: grippers/jaw.yaml")
BUNDLED_HEADER = tc.HEADER.replace("{pad: {rectangle: [0.02, 0.03]}}", "parallel-jaw")


def _pose(pose: str, width: str = "width: 0.08\n", header: str = POSE_HEADER) -> str:
    return tc.job_text(f"id: p\npose: {pose}\n{width}", header=header)


def _contact(contact: str) -> str:
    return tc.job_text(tc.good(), f"id: bad\ncontacts:\n  - {contact}\n")


UNIT_LENGTH = "a unit length is not a JSON Schema rule"
NON_FINITE = "NaN and infinity are numbers to a JSON Schema"
NOT_READABLE = "the text is not a readable document"
FILES = "files on disk are not in the text"
GRIPPER = "what a candidate needs depends on its gripper, another document"
ROTATION = "a proper rotation is not a JSON Schema rule"


def _beyond(match: str) -> str | None:
    """Why a fault a test_config table matches is beyond a schema (None: it is not)."""
    rules = [("length", UNIT_LENGTH), ("finite", NON_FINITE), ("parallel", "two vectors' "
             "angle is not a JSON Schema rule"), ("non-zero", UNIT_LENGTH),
             ("determinant", ROTATION), ("orthonormal", ROTATION), ("last row", ROTATION),
             ("invalid YAML", NOT_READABLE)]
    return next((why for word, why in rules if word in match), None)


def _bounded(value: str, match: str) -> str | None:
    """`_beyond` for a field with a range: an infinity is beyond its maximum."""
    return None if "inf" in value else _beyond(match)


BAD: list[Bad] = []

# test_config's tables
for units, match in tc.UNITS_ERRORS:
    BAD.append(Bad(f"units-{units}", _text(tc.job_text(tc.good()).replace(
        "units: m", f"units: {units}"))))
for mass, match in tc.MASS_ERRORS:
    BAD.append(Bad(f"mass-{mass}", _text(tc.job_text(tc.good()).replace(
        "mass: 0.5", f"mass: {mass}")), beyond_schema=_bounded(mass, match)))
for contact, match in tc.CONTACT_PARAM_ERRORS:
    BAD.append(Bad(f"contact-{contact}", _text(tc.HEADER + f"contact: {contact}\n"
                                               + tc.candidates(tc.good())),
                   beyond_schema=_beyond(match)))
for gravity, match in tc.GRAVITY_ERRORS:
    BAD.append(Bad(f"gravity-{gravity}", _text(tc.HEADER + f"gravity: {gravity}\n"
                                               + tc.candidates(tc.good())),
                   beyond_schema=_bounded(gravity, match)))
for contact, field, match in tc.CONTACT_FIELD_ERRORS:
    BAD.append(Bad(f"contact-field-{contact}", _text(_contact(contact)),
                   beyond_schema=_beyond(match)))
for q, match in tc.QUATERNION_ERRORS:
    BAD.append(Bad(f"quaternion-{q}", _text(_pose(f"{{position: [0, 0, 0], quaternion: {q}}}"),
                                            JAW), beyond_schema=_beyond(match)))
for m, match in tc.MATRIX_ERRORS:
    BAD.append(Bad(f"matrix-{m}", _text(_pose(f"{{matrix: {m}}}"), JAW),
                   beyond_schema=_beyond(match)))
for content, match in tc.GRIPPER_FILE_ERRORS:
    BAD.append(Bad(f"gripper-file-{content!r}", _text(_pose(
        "{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}"), {"grippers/jaw.yaml": content}),
        faulty="grippers/jaw.yaml", beyond_schema=_beyond(match)))

# test_config's single cases
GOOD = tc.job_text(tc.good())
BAD += [
    Bad("missing-version", _text(GOOD.replace("version: 1\n", ""))),
    *[Bad(f"version-{v}", _text(GOOD.replace("version: 1", f"version: {v}")))
      for v in ("2", "true", "'1'")],
    Bad("unknown-top-key", _text(GOOD.replace("candidates:", "candidate:"))),
    Bad("empty-file", _text("")),
    Bad("not-a-mapping", _text("- 1\n- 2\n")),
    Bad("candidates-not-a-list", _text(tc.HEADER + "candidates: {id: g001}\n")),
    Bad("bad-yaml", _text("version: 1\nobject:\n  mesh: obj.ply\n mass: 0.5\n"),
        beyond_schema=NOT_READABLE),
    Bad("not-utf8", _bytes(b"version: 1\nobject: \xff\n"), beyond_schema=NOT_READABLE),
    Bad("duplicate-key", _text(tc.HEADER.replace("mass: 0.5}", "mass: 0.5, mass: 5}")
                               + tc.candidates(tc.good())),
        beyond_schema="YAML 1.2 readers refuse duplicate keys before a schema sees them"),
    Bad("billion-laughs", _text(tc.billion_laughs())),  # its keys are no candidate file's
    Bad("missing-mesh", _text(GOOD.replace("mesh: obj.ply", "mesh: missing.stl")),
        beyond_schema=FILES),
    Bad("zero-normal", _text(tc.job_text(tc.good("a"), tc.good("b").replace(
        "normal: [0, 1, 0]", "normal: [0, 0, 0]"))), beyond_schema=UNIT_LENGTH),
    Bad("unknown-contact-key", _text(_contact("{point: [0, 0, 0], normals: [0, 1, 0]}"))),
    Bad("missing-normal", _text(_contact("{point: [0, 0, 0]}"))),
    Bad("unknown-candidate-key", _text(tc.job_text(tc.good("x") + "widht: 0.1\n"))),
    Bad("candidate-without-id", _text(tc.job_text(tc.good(),
                                                  textwrap.dedent(tc.TWO_PADS)))),
    Bad("candidate-not-a-mapping", _text(tc.job_text(tc.good(), "[1, 2]"))),
    # '#' marks the id of a candidate without one (its index)
    Bad("id-starting-with-the-mark", _text(tc.job_text(tc.good("'#1'")))),
    Bad("duplicate-ids", _text(tc.job_text(tc.good("a"), tc.good("a"))),
        beyond_schema="unique ids across items are not a JSON Schema rule"),
    Bad("contacts-and-pose", _text(tc.job_text(tc.good("both") + "pose: {position: [0, 0, 0],"
                                               " quaternion: [1, 0, 0, 0]}\nwidth: 0.1\n"))),
    Bad("neither-contacts-nor-pose", _text(tc.job_text("id: neither\n"))),
    Bad("width-with-contacts", _text(tc.job_text(tc.good("w") + "width: 0.1\n"))),
    Bad("zero-gravity-direction", _text(tc.job_text(tc.good("h")
                                                    + "gravity_direction: [0, 0, 0]\n")),
        beyond_schema=UNIT_LENGTH),
    Bad("pose-without-width", _text(_pose("{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}",
                                          width=""), JAW), beyond_schema=GRIPPER),
    Bad("pose-zero-width", _text(_pose("{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}",
                                       width="width: 0\n"), JAW)),
    Bad("pose-both-forms", _text(_pose("{position: [0, 0, 0], quaternion: [1, 0, 0, 0], "
                                       "matrix: [[1]]}"), JAW)),
    Bad("pose-without-fingers", _text(_pose("{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}",
                                            header=tc.HEADER)), beyond_schema=GRIPPER),
    Bad("contact-without-any-pad", _text(tc.job_text(tc.good(), header=tc.HEADER.replace(
        "gripper: {pad: {rectangle: [0.02, 0.03]}}\n", ""))), beyond_schema=GRIPPER),
    # the defect of issue 9: validate passed it, score failed it ("no pad shape")
    Bad("contact-without-pad-on-a-bundled-gripper",
        _text(tc.job_text(tc.good(), header=BUNDLED_HEADER)), beyond_schema=GRIPPER),
    Bad("contact-without-pad-on-a-gripper-file", _text(tc.job_text(tc.good(),
                                                                   header=POSE_HEADER), JAW),
        beyond_schema=GRIPPER),
    Bad("width-above-max-width", _text(_pose(
        "{position: [0, 0, 0.2], quaternion: [1, 0, 0, 0]}", "width: 0.1\n",
        header=BUNDLED_HEADER)), beyond_schema=GRIPPER),
    Bad("missing-gripper-file", _text(tc.job_text(tc.good(), header=tc.HEADER.replace(
        "{pad: {rectangle: [0.02, 0.03]}}", "no/such.yaml"))), beyond_schema=FILES),
    Bad("unknown-bundled-gripper", _text(tc.job_text(tc.good(), header=tc.HEADER.replace(
        "{pad: {rectangle: [0.02, 0.03]}}", "no-such-gripper-name"))),
        beyond_schema="a bundled name and a path are both strings"),
    Bad("inline-gripper-unknown-key", _text(tc.job_text(tc.good(), header=tc.HEADER.replace(
        "gripper: {pad:", "gripper: {pads:")))),
    # read as YAML 1.2 reads it: 1:30 is a string (YAML 1.1 made it the integer 90)
    Bad("sexagesimal-gravity", _text(tc.HEADER + "gravity: 1:30\n" + tc.candidates(tc.good()))),
    # and yes is a string (YAML 1.1 made it true)
    Bad("yes-mass", _text(GOOD.replace("mass: 0.5", "mass: yes"))),
]


# test_cli's whole-file table, on its own document
def _cli_doc(change) -> Callable[[Path], None]:
    def build(folder: Path) -> None:
        if isinstance(change, str):
            (folder / INPUT).write_text(change)
            return
        doc = test_cli.box_doc(Path("box.stl"), [{"id": "sym", "contacts": test_cli.pair(0.0)}])
        change(doc)
        (folder / INPUT).write_text(yaml.safe_dump(doc, sort_keys=False))
    return build


_CLI_BEYOND = {"bad-yaml": NOT_READABLE, "missing-mesh": FILES,
               "unreadable-mesh": "whether a file holds a mesh is found by loading it",
               "nan-mass": NON_FINITE}  # an infinity is beyond a bounded field's maximum
for name, (change, _) in test_cli.WHOLE_FILE_ERRORS.items():
    BAD.append(Bad(f"cli-{name}", _cli_doc(change), beyond_schema=_CLI_BEYOND.get(name)))


# test_gripper's gripper file table: a copy of the bundled parallel jaw, changed
def _gripper_doc(change) -> Callable[[Path], None]:
    def build(folder: Path) -> None:
        test_gripper.jaw_copy(folder, change)
        cands = [{"id": "top", "pose": {"position": [0.0, 0.0, 0.025],
                                        "quaternion": test_gripper.TOP}, "width": 0.08}]
        doc = test_gripper.job(folder / "box.stl", cands, gripper="my-jaw.yaml")
        (folder / INPUT).write_text(yaml.safe_dump(doc, sort_keys=False))
    return build


_GRIPPER_BEYOND = {"non-unit-closing": UNIT_LENGTH, "zero-closing": UNIT_LENGTH,
                   "pad-axis-not-orthogonal": "two vectors' angle is not a JSON Schema rule",
                   "missing-link-mesh": FILES, "bad-palm-quaternion": UNIT_LENGTH}
for name, (change, _, _) in test_gripper.GRIPPER_ERRORS.items():
    BAD.append(Bad(f"gripper-{name}", _gripper_doc(change), faulty="my-jaw.yaml",
                   beyond_schema=_GRIPPER_BEYOND.get(name)))


# paths no file system can open (issue 10: each was a traceback)
def _looped(name: str, text: str) -> Callable[[Path], None]:
    def build(folder: Path) -> None:
        (folder / f"{name}.a").symlink_to(f"{name}.b")
        (folder / f"{name}.b").symlink_to(f"{name}.a")
        (folder / INPUT).write_text(text)
    return build


LONG_PATH = "a/" * 2500 + "jaw.yaml"  # 5,008 characters, more than any file system opens
BAD += [
    Bad("mesh-symlink-loop", _looped("loop", GOOD.replace("mesh: obj.ply", "mesh: loop.a")),
        beyond_schema=FILES),
    Bad("gripper-symlink-loop", _looped("loop", _pose(
        "{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}", header=tc.HEADER.replace(
            "{pad: {rectangle: [0.02, 0.03]}}", "./loop.a"))), beyond_schema=FILES),
    Bad("mesh-nul-byte", _text(GOOD.replace("mesh: obj.ply", 'mesh: "obj\\0.ply"')),
        beyond_schema=FILES),
    Bad("gripper-nul-byte", _text(_pose("{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}",
                                        header=POSE_HEADER.replace(
                                            "grippers/jaw.yaml", '"grippers/jaw\\0.yaml"')),
                                  JAW), beyond_schema=FILES),
    Bad("mesh-unknown-user", _text(GOOD.replace("mesh: obj.ply",
                                                "mesh: ~no-such-user-x9/obj.ply")),
        beyond_schema=FILES),
    Bad("gripper-unknown-user", _text(_pose(
        "{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}", header=POSE_HEADER.replace(
            "grippers/jaw.yaml", "~no-such-user-x9/jaw.yaml")), JAW), beyond_schema=FILES),
    Bad("gripper-path-5000-characters", _text(_pose(
        "{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}", header=POSE_HEADER.replace(
            "grippers/jaw.yaml", LONG_PATH)), JAW), beyond_schema=FILES),
    Bad("gripper-pad-circle-1e300", _text(GOOD.replace("{rectangle: [0.02, 0.03]}",
                                                       "{circle: 1.0e300}"))),
    Bad("gripper-pad-rectangle-1e-300", _text(GOOD.replace("[0.02, 0.03]",
                                                           "[1e-300, 1e-300]"))),
    Bad("gripper-pad-circle-empty-list", _text(GOOD.replace("{rectangle: [0.02, 0.03]}",
                                                            "{circle: []}"))),
]
# files of another kind, whose text no message may repeat
PASSWD = "root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n"
SECRET = "services: {db: {password: hunter2}}\n"
BAD += [
    Bad("gripper-file-of-another-kind", _text(_pose(
        "{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}"), {"grippers/jaw.yaml": PASSWD}),
        faulty="grippers/jaw.yaml"),
    Bad("gripper-file-a-mapping-of-other-keys", _text(_pose(
        "{position: [0, 0, 0], quaternion: [1, 0, 0, 0]}"), {"grippers/jaw.yaml": SECRET}),
        faulty="grippers/jaw.yaml"),
    Bad("candidate-file-of-another-kind", _text(PASSWD)),
    Bad("candidate-file-a-mapping-of-other-keys", _text(SECRET)),
]
for name, change in {
        "palm-quaternion-of-strings":
            lambda s: s["palm"].update(quaternion=["1", "0", "0", "0"]),
        "units-a-list": lambda s: s.update(units=["m"]),
        "finger-pad-circle-empty-list": lambda s: s["fingers"][0].update(pad={"circle": []}),
        "finger-pad-circle-1e300": lambda s: s["fingers"][0].update(pad={"circle": 1e300})}.items():
    BAD.append(Bad(f"gripper-{name}", _gripper_doc(change), faulty="my-jaw.yaml"))

# test_urdf's table: URDF grippers written inline, each fault named by its field
def _urdf_doc(change) -> Callable[[Path], None]:
    def build(folder: Path) -> None:
        (folder / INPUT).write_text(yaml.safe_dump({
            "version": 1, "object": {"mesh": "box.stl", "mass": 0.2},
            "gripper": test_urdf.bad_gripper(change),
            "candidates": [{"id": "p", "pose": {"position": [0, 0, 0], "quaternion": [1, 0, 0, 0]},
                            "width": 0.1}]}, sort_keys=False))
    return build


for name, (change, field, _) in test_urdf.URDF_ERRORS.items():
    BAD.append(Bad(f"urdf-{name}", _urdf_doc(change),
                   beyond_schema=None if name == "one-finger" else FILES))

assert len({b.name for b in BAD}) == len(BAD), "case names must be unique"


# planner output (issue 11): array references, their files, manifests and globs
def _arrays(reference: str, arrays: dict, header: str = BUNDLED_HEADER,
            files: dict | None = None) -> Callable[[Path], None]:
    """A candidate file whose candidates are ``reference``, beside the array files
    ``arrays`` ({name: builder(folder) -> None})."""
    def build(folder: Path) -> None:
        for name, make in arrays.items():
            make(folder / name)
        _text(header + f"candidates: {reference}\n", files)(folder)
    return build


def _npz(**columns):
    import numpy as np
    return lambda path: np.savez(path, **{k: v() for k, v in columns.items()})


def _top(n: int = 2):
    import numpy as np
    t = np.tile(np.eye(4), (n, 1, 1))
    t[:, :3, :3] = np.diag([1.0, -1.0, -1.0])
    t[:, 2, 3] = 0.03
    return t


def _tilted():
    t = _top()
    t[1, 0, 0] += 0.01  # beyond 1e-3 of a rotation
    return t


def _pickled():
    import numpy as np
    return np.array([{1: _top()}], dtype=object)


ARRAY = "array file contents are not in the text"
BAD += [
    Bad("array-missing-file", _arrays("{file: none.npz, transforms: t}", {}), beyond_schema=FILES),
    Bad("array-missing-key", _arrays("{file: g.npz, transforms: poses}",
                                     {"g.npz": _npz(transforms=_top)}), beyond_schema=ARRAY),
    Bad("array-pickled", _arrays("{file: g.npz, transforms: pred_grasps_cam, widths: 0.08}",
                                 {"g.npz": _npz(pred_grasps_cam=_pickled)}), beyond_schema=ARRAY),
    Bad("array-widths-of-another-length", _arrays(
        "{file: g.npz, transforms: t, widths: w}",
        {"g.npz": _npz(t=_top, w=lambda: _top(3)[:, 0, 0])}), beyond_schema=ARRAY),
    Bad("array-unknown-key", _arrays("{file: g.npz, transforms: t, width: 0.08}",
                                     {"g.npz": _npz(t=_top)})),
    Bad("array-negative-width", _arrays("{file: g.npz, transforms: t, widths: -0.08}",
                                        {"g.npz": _npz(t=_top)})),
    Bad("array-row-not-a-rotation", _arrays("{file: g.npz, transforms: t, widths: 0.08}",
                                            {"g.npz": _npz(t=_tilted)}), beyond_schema=ARRAY),
    Bad("array-row-above-max-width", _arrays("{file: g.npz, transforms: t, widths: 0.5}",
                                             {"g.npz": _npz(t=_top)}), beyond_schema=ARRAY),
    Bad("array-without-width", _arrays("{file: g.npz, transforms: t}",
                                       {"g.npz": _npz(t=_top)}, header=POSE_HEADER,
                                       files=JAW), beyond_schema=GRIPPER),
    Bad("array-without-a-gripper-with-fingers", _arrays("{file: g.npz, transforms: t, widths: 0.08}",
                                                        {"g.npz": _npz(t=_top)},
                                                        header=tc.HEADER), beyond_schema=GRIPPER),
    Bad("array-duplicate-ids", _arrays(
        "{file: g.npz, transforms: t, widths: 0.08, ids: i}",
        {"g.npz": _npz(t=_top, i=lambda: __import__("numpy").array(["a", "a"]))}),
        beyond_schema=ARRAY),
    Bad("array-of-another-file-kind", _arrays("{file: g.txt, transforms: t}",
                                              {"g.txt": lambda p: p.write_text("1 2 3\n")}),
        beyond_schema=FILES),
    Bad("object-scale-zero", _text(GOOD.replace("mass: 0.5", "mass: 0.5, scale: 0"))),
    Bad("object-name-empty", _text(GOOD.replace("mass: 0.5", "mass: 0.5, name: ''"))),
    # a manifest as the file named: no candidate file, so any schema of one refuses it
    Bad("manifest-in-a-cycle", _text("manifest: [input.yaml]\n")),
    Bad("manifest-entry-not-a-path", _text("manifest: [3]\n")),
    Bad("manifest-glob-matching-nothing", _text("manifest: ['nothing/*.yaml']\n")),
    Bad("manifest-listing-a-bad-file", _text("manifest: [other.yaml]\n",
                                             {"other.yaml": "version: 1\n"})),
]
assert len({b.name for b in BAD}) == len(BAD), "case names must be unique"


# ACRONYM grasp files (HDF5), named by a manifest: the candidate file of these cases
def _acronym(change=None) -> Callable[[Path], None]:
    def build(folder: Path) -> None:
        import h5py
        import numpy as np
        (folder / "meshes").mkdir(exist_ok=True)
        (folder / "meshes" / "box.stl").write_bytes((folder / "box.stl").read_bytes())
        (folder / "grasps").mkdir(exist_ok=True)
        data = {"object/file": "meshes/box.stl", "object/scale": 1.0, "object/mass": 0.3,
                "object/friction": 1.0, "gripper/type": "panda",
                "gripper/configuration": 0.04, "grasps/transforms": _top(),
                "grasps/qualities/flex/object_in_gripper": np.array([1, 0])}
        if change is not None:
            change(data)
        with h5py.File(folder / "grasps" / "box.h5", "w") as f:
            for key, value in data.items():
                f[key] = value
        (folder / INPUT).write_text("manifest: [grasps/box.h5]\n")
    return build


HDF5 = "an HDF5 file is not text a JSON Schema reads"
BAD += [
    Bad("acronym-unknown-gripper-type", _acronym(lambda d: d.update({"gripper/type": "robotiq"})),
        faulty="grasps/box.h5", beyond_schema=HDF5),
    Bad("acronym-mesh-not-found", _acronym(lambda d: d.update({"object/file": "meshes/no.obj"})),
        faulty="grasps/box.h5", beyond_schema=HDF5),
    Bad("acronym-label-of-another-length", _acronym(lambda d: d.update(
        {"grasps/qualities/flex/object_in_gripper": [1, 0, 1]})), faulty="grasps/box.h5",
        beyond_schema=HDF5),
    # without grasps/transforms it is no ACRONYM file: an HDF5 file of another layout
    Bad("acronym-without-transforms", _acronym(lambda d: d.pop("grasps/transforms")),
        faulty="grasps/box.h5", beyond_schema=HDF5),
    Bad("acronym-friction-beyond-range", _acronym(lambda d: d.update({"object/friction": 50.0})),
        faulty="grasps/box.h5", beyond_schema=HDF5),
]
assert len({b.name for b in BAD}) == len(BAD), "case names must be unique"
