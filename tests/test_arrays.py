"""Array files as candidates (docs/input.md, "Array files"): the same poses as .npy, .npz
(stored and compressed) and HDF5 give the same candidates, the YAML matrix's; frames, ids,
widths, the rotation tolerances and every fault of a file or a row; pickles refused with the
lines that convert them; a million rows stream in bounded memory."""

from __future__ import annotations

import multiprocessing
import os
import pickle
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import h5py
import numpy as np
import pytest

from softgrasp_cli import tolerances
from softgrasp_cli.errors import InputError
from softgrasp_cli.input.arrays import BLOCK, ArrayCandidates, open_reference
from softgrasp_cli.input.schema import Candidate

SOURCE = "batch.yaml"


def rotations(q: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations of unit quaternions (w, x, y, z): the closed form."""
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)


def poses(n: int, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    out = np.tile(np.eye(4), (n, 1, 1))
    out[:, :3, :3] = rotations(q / np.linalg.norm(q, axis=1, keepdims=True))
    out[:, :3, 3] = rng.uniform(-0.2, 0.2, size=(n, 3))
    return out


def polar(r: np.ndarray) -> np.ndarray:
    """The nearest rotation R (R^T R)^(-1/2), by an eigendecomposition (not an SVD)."""
    vals, vecs = np.linalg.eigh(r.T @ r)
    return r @ vecs @ np.diag(vals ** -0.5) @ vecs.T


def save(tmp_path: Path, kind: str, arrays: dict, name: str = "grasps") -> dict:
    """Write ``arrays`` as a ``kind`` file; the reference that names them."""
    if kind == "npy":
        path = tmp_path / f"{name}.npy"
        np.save(path, arrays["transforms"])
        return {"file": path.name}
    if kind in ("npz", "npz-compressed"):
        path = tmp_path / f"{name}.npz"
        (np.savez_compressed if kind == "npz-compressed" else np.savez)(path, **arrays)
    else:
        path = tmp_path / f"{name}.h5"
        with h5py.File(path, "w") as f:
            for k, v in arrays.items():
                f[f"data/{k}"] = v
    prefix = "data/" if kind == "h5" else ""
    return {"file": path.name, **{k: prefix + k for k in arrays}}


def open_(ref, tmp_path) -> ArrayCandidates:
    return open_reference(ref, tmp_path, SOURCE)


def fault(ref, tmp_path) -> InputError:
    with pytest.raises(InputError) as info:
        open_(ref, tmp_path)
    assert info.value.file == SOURCE and info.value.candidate is None
    return info.value


KINDS = ("npy", "npz", "npz-compressed", "h5")


# --------------------------------------------------------------------------------------
# The same candidates from every file kind


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_gives_the_yaml_matrix_candidates(tmp_path, kind):
    t = poses(BLOCK + 37)  # two blocks
    rows = open_(save(tmp_path, kind, {"transforms": t}), tmp_path)
    assert len(rows) == len(t)
    items = list(rows)
    for k in (0, 1, BLOCK - 1, BLOCK, len(t) - 1):
        yaml = Candidate.model_validate({"id": str(k), "pose": {"matrix": t[k].tolist()},
                                         "width": 0.05})
        assert np.array_equal(items[k].pose, yaml.pose)
        assert items[k].id == str(k) and items[k].width is None
        assert items[k].contacts is None and items[k].gravity_direction is None
        assert items[k].warnings == () and items[k].kind == "pose"
        assert items[k].pose.dtype == np.float64 and not items[k].pose.flags.writeable
    assert max(np.abs(c.pose - p).max() for c, p in zip(items, t)) < 4e-15


def test_the_kinds_agree_with_each_other(tmp_path):
    t = poses(300)
    w = np.linspace(0.01, 0.08, 300)
    ids = np.arange(300) * 7 + 3
    got = []
    for kind in KINDS:
        folder = tmp_path / kind
        folder.mkdir()
        arrays = {"transforms": t} if kind == "npy" else {"transforms": t, "widths": w,
                                                           "ids": ids}
        ref = save(folder, kind, arrays)
        if kind == "npy":
            ref["widths"] = 0.05
        got.append(list(open_(ref, folder)))
    for items in got[2:]:
        assert [c.id for c in items] == [c.id for c in got[1]]
        assert [c.width for c in items] == w.tolist()
    for items in got[1:]:
        assert all(np.array_equal(a.pose, b.pose) for a, b in zip(items, got[0]))
    assert [c.id for c in got[1]] == [str(i) for i in ids]
    assert {c.width for c in got[0]} == {0.05}


def test_random_access_equals_iteration(tmp_path):
    t = poses(2 * BLOCK + 5)
    rows = open_(save(tmp_path, "npz-compressed", {"transforms": t}), tmp_path)
    items = list(rows)
    for k in (2 * BLOCK + 4, 3, BLOCK, 0, -1, -len(t)):
        assert np.array_equal(rows[k].pose, items[k].pose) and rows[k].id == items[k].id
    with pytest.raises(IndexError):
        rows[len(t)]
    assert rows.labels(0) is None and rows.label_names == ()
    assert list(rows.ids()) == [str(k) for k in range(len(t))]
    assert rows.path == tmp_path / "grasps.npz"


def test_a_frame_maps_the_poses_into_the_object_frame(tmp_path):
    t = poses(20)
    frame = poses(1, seed=11)[0]
    ref = save(tmp_path, "npz", {"transforms": t})
    items = list(open_({**ref, "frame": {"matrix": frame.tolist()}}, tmp_path))
    assert max(np.abs(c.pose - frame @ p).max() for c, p in zip(items, t)) < 4e-15
    # the same frame as a position and a quaternion (w, x, y, z)
    q = np.array([0.5, 0.5, -0.5, 0.5])
    frame = np.eye(4)
    frame[:3, :3] = rotations(q[None])[0]
    frame[:3, 3] = [0.1, -0.2, 0.3]
    items = list(open_({**ref, "frame": {"position": [0.1, -0.2, 0.3], "wxyz": q.tolist()}},
                       tmp_path))
    assert max(np.abs(c.pose - frame @ p).max() for c, p in zip(items, t)) < 4e-15


def test_a_bad_frame_is_a_fault_of_the_reference(tmp_path):
    ref = save(tmp_path, "npz", {"transforms": poses(3)})
    sheared = np.eye(4)
    sheared[0, 1] = 0.01
    e = fault({**ref, "frame": {"matrix": sheared.tolist()}}, tmp_path)
    assert e.field == "candidates.frame.matrix" and "orthonormal" in e.message
    e = fault({**ref, "frame": {"quaternion": [1, 0, 0, 0]}}, tmp_path)
    assert e.field.startswith("candidates.frame") and "position" in e.message


# --------------------------------------------------------------------------------------
# Rotations: projected within the tolerance, refused beyond it


def noisy(rotation: np.ndarray, size: float) -> np.ndarray:
    """A rotation perturbed so that its largest |R^T R - I| entry is about ``size``."""
    return rotation @ (np.eye(3) + np.diag([size / 2, 0.0, -size / 2]))


def test_a_rotation_within_the_tolerance_is_projected_with_a_warning(tmp_path):
    t = poses(4)
    t[1, :3, :3] = noisy(t[1, :3, :3], 5e-4)
    t[2, :3, :3] = noisy(t[2, :3, :3], 5e-7)   # within ROTATION: silent
    items = list(open_(save(tmp_path, "h5", {"transforms": t}), tmp_path))
    assert all(isinstance(c, Candidate) for c in items)
    assert np.abs(items[1].pose[:3, :3] - polar(t[1, :3, :3])).max() < 1e-14
    assert np.abs(items[1].pose[:3, :3].T @ items[1].pose[:3, :3] - np.eye(3)).max() < 4e-15
    (warning,) = items[1].warnings
    yaml = Candidate.model_validate({"id": "a", "pose": {"matrix": t[1].tolist()}, "width": 1})
    assert warning == yaml.warnings[0].replace("pose.matrix", "transforms")
    assert "rotation part projected to the nearest rotation" in warning and "0.0005" in warning
    assert items[2].warnings == () and items[0].warnings == ()


def test_a_rotation_beyond_the_tolerance_is_an_error_of_its_row(tmp_path):
    t = poses(5)
    t[1, :3, :3] = noisy(t[1, :3, :3], 2 * tolerances.ROTATION_PROJECT)
    t[2, :3, :3] = -t[2, :3, :3]                   # a reflection
    t[3, 3] = [0.0, 0.0, 0.1, 1.0]                 # not a rigid transform
    t[4, 0, 3] = np.nan
    items = list(open_(save(tmp_path, "npy", {"transforms": t}), tmp_path))
    assert isinstance(items[0], Candidate)
    for k, field, words in [(1, "candidates[1].transforms", "orthonormal (max |R^T R - I| "
                                                             "within 0.001), got 0.002"),
                            (2, "candidates[2].transforms", "determinant +1, got -1 (a "
                                                             "reflection)"),
                            (3, "candidates[3].transforms[3]", "last row must be [0, 0, 0, 1]"),
                            (4, "candidates[4].transforms", "must be finite numbers, got nan "
                                                             "at [0, 3]")]:
        e = items[k]
        assert isinstance(e, InputError), k
        assert (e.file, e.candidate, e.field) == (SOURCE, str(k), field)
        assert words in e.message, e.message
    yaml = {"id": "x", "width": 1, "pose": {"matrix": t[1].tolist()}}
    with pytest.raises(Exception, match="got 0.002"):
        Candidate.model_validate(yaml)


# --------------------------------------------------------------------------------------
# Widths and ids


def test_widths_an_array_or_one_number(tmp_path):
    t = poses(4)
    w = np.array([0.02, -0.01, 0.0, np.inf])
    items = list(open_(save(tmp_path, "npz", {"transforms": t, "widths": w}), tmp_path))
    assert items[0].width == 0.02
    assert [(e.field, e.message) for e in items[1:]] == [
        ("candidates[1].widths", "must be > 0, got -0.01"),
        ("candidates[2].widths", "must be > 0, got 0"),
        ("candidates[3].widths", "must be a finite number, got inf")]
    ref = save(tmp_path, "npy", {"transforms": t})
    assert {c.width for c in open_({**ref, "widths": 0.07}, tmp_path)} == {0.07}
    for bad in (0, -1, float("nan"), True, "0.05 m"):
        e = fault({**save(tmp_path, "npz", {"transforms": t}), "widths": bad}, tmp_path)
        assert e.field == "candidates.widths"


def test_widths_and_ids_have_a_row_each(tmp_path):
    t = poses(5)
    e = fault(save(tmp_path, "npz", {"transforms": t, "widths": np.ones(4)}), tmp_path)
    assert e.field == "candidates.widths" and "shape (5,)" in e.message and "(4,)" in e.message
    e = fault(save(tmp_path, "h5", {"transforms": t, "ids": np.arange(6)}), tmp_path)
    assert e.field == "candidates.ids" and "shape (5,)" in e.message and "(6,)" in e.message


def test_ids_integers_or_strings(tmp_path):
    t = poses(6)
    ids = np.array(["a", "b", "a", "#3", " ", "c"])
    for kind in ("npz", "h5"):
        folder = tmp_path / kind
        folder.mkdir()
        arrays = {"transforms": t, "ids": ids if kind == "npz" else ids.astype("S")}
        rows = open_(save(folder, kind, arrays), folder)
        items = list(rows)
        assert [c.id for c in items if isinstance(c, Candidate)] == ["a", "b", "c"]
        dup, marked, blank = items[2], items[3], items[4]
        assert (dup.candidate, dup.field) == ("a", "candidates[2].ids")
        assert dup.message == "duplicate id 'a'; first used by row 0"
        assert (marked.candidate, marked.field) == ("#3", "candidates[3].ids")
        assert "must not start with '#'" in marked.message
        assert blank.candidate == "#4" and "non-empty" in blank.message
        assert list(rows.ids()) == ["a", "b", "a", "#3", "#4", "c"]
    e = fault(save(tmp_path, "npz", {"transforms": t, "ids": np.arange(6.0)}), tmp_path)
    assert e.field == "candidates.ids" and "integers or strings" in e.message


def test_duplicate_ids_found_among_many(tmp_path):
    n = 3 * BLOCK
    ids = np.arange(n) * 2
    ids[[BLOCK + 1, 2 * BLOCK + 7, 9]] = ids[5]   # three repeats of row 5's id
    rows = open_(save(tmp_path, "npz", {"transforms": poses(n), "ids": ids}), tmp_path)
    errors = {k: c for k, c in enumerate(rows) if isinstance(c, InputError)}
    assert sorted(errors) == [9, BLOCK + 1, 2 * BLOCK + 7]
    assert all(e.message == "duplicate id '10'; first used by row 5" for e in errors.values())


# --------------------------------------------------------------------------------------
# Faults of the file


def test_faults_of_the_reference(tmp_path):
    t = poses(3)
    ref = save(tmp_path, "npz", {"transforms": t, "widths": np.ones(3)})
    cases = [
        ({**ref, "file": "gone.npz"}, "candidates.file", "array file not found"),
        ({**ref, "transforms": "poses"}, "candidates.transforms",
         "no array 'poses' in grasps.npz (its arrays: transforms, widths)"),
        ({**ref, "transform": "x"}, "candidates", "did you mean 'transforms'"),
        ({"file": ref["file"]}, "candidates", "missing required key 'transforms'"),
        ({**ref, "transforms": "widths"}, "candidates.transforms", "shape (N, 4, 4)"),
        ({**ref, "ids": 3}, "candidates.ids", "must be the key of an array"),
    ]
    for bad, field, words in cases:
        e = fault(bad, tmp_path)
        assert e.field == field and words in e.message, (bad, e)
    (tmp_path / "grasps.csv").write_text("1,2\n")
    e = fault({"file": "grasps.csv"}, tmp_path)
    assert e.field == "candidates.file" and ".npy, .npz, .h5, .hdf5" in e.message
    e = fault("grasps.npz", tmp_path)
    assert e.field == "candidates" and "a mapping {file: ..., transforms: ...}" in e.message


def test_faults_of_the_arrays(tmp_path):
    t = poses(3)
    np.save(tmp_path / "c.npy", t.astype(np.complex128))
    assert "real numbers" in fault({"file": "c.npy"}, tmp_path).message
    np.save(tmp_path / "s.npy", np.array(["a", "b"]))
    assert "real numbers" in fault({"file": "s.npy"}, tmp_path).message
    np.save(tmp_path / "flat.npy", t.reshape(3, 16))
    e = fault({"file": "flat.npy"}, tmp_path)
    assert "shape (N, 4, 4)" in e.message and "(3, 16)" in e.message
    np.save(tmp_path / "f.npy", np.asfortranarray(t))
    assert "Fortran order" in fault({"file": "f.npy"}, tmp_path).message
    data = (tmp_path / "c.npy").read_bytes()
    (tmp_path / "cut.npy").write_bytes(data[:len(data) // 2])
    assert "truncated" in fault({"file": "cut.npy"}, tmp_path).message
    (tmp_path / "text.npz").write_text("not a zip")
    e = fault({"file": "text.npz", "transforms": "t"}, tmp_path)
    assert e.field == "candidates.file" and "not an .npz (zip) archive" in e.message
    (tmp_path / "text.h5").write_text("not hdf5")
    assert "not an HDF5 file" in fault({"file": "text.h5", "transforms": "t"}, tmp_path).message
    ref = save(tmp_path, "h5", {"transforms": t})
    e = fault({**ref, "transforms": "data"}, tmp_path)
    assert "a group, not a dataset" in e.message and "data/transforms" in e.message
    e = fault({**ref, "transforms": "data/transform"}, tmp_path)
    assert "no such dataset" in e.message and "did you mean 'data/transforms'" in e.message
    np.save(tmp_path / "t.npy", t)
    e = fault({"file": "t.npy", "ids": "ids"}, tmp_path)
    assert e.field == "candidates.ids" and "holds one array" in e.message
    assert len(open_({"file": "t.npy", "transforms": "anything"}, tmp_path)) == 3


def test_an_empty_array_gives_no_candidates(tmp_path):
    rows = open_(save(tmp_path, "npz", {"transforms": np.zeros((0, 4, 4)),
                                        "ids": np.zeros(0, int)}), tmp_path)
    assert len(rows) == 0 and list(rows) == []


# --------------------------------------------------------------------------------------
# Pickles are never loaded


def contact_graspnet(path: Path) -> dict:
    """An .npz as Contact-GraspNet writes it: a dict of (n, 4, 4) grasps per segment."""
    grasps = {1: poses(3, seed=1), 4: poses(2, seed=2)}
    np.savez(path, pred_grasps_cam=grasps, scores={1: np.ones(3), 4: np.ones(2)})
    return grasps


def test_a_pickled_array_is_refused_with_the_lines_that_convert_it(tmp_path, monkeypatch):
    grasps = contact_graspnet(tmp_path / "predictions.npz")
    e = fault({"file": "predictions.npz", "transforms": "pred_grasps_cam"}, tmp_path)
    assert e.field == "candidates.transforms"
    assert "pickled Python objects" in e.message and "never loads" in e.message
    # the lines the message gives convert the file (run on this trusted one)
    code = e.message.split("plain (N, 4, 4) array: ")[1]
    monkeypatch.chdir(tmp_path)
    exec(code.replace("; ", "\n"), {"np": np})
    items = list(open_({"file": "predictions_plain.npz", "transforms": "transforms"}, tmp_path))
    assert np.allclose([c.pose for c in items], np.concatenate(list(grasps.values())),
                       atol=4e-15)


def test_pickles_are_never_unpickled(tmp_path, monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("unpickled")
    contact_graspnet(tmp_path / "p.npz")
    np.save(tmp_path / "d.npy", {"a": 1}, allow_pickle=True)
    (tmp_path / "raw.npy").write_bytes(pickle.dumps(poses(2)))
    monkeypatch.setattr(pickle, "load", forbidden)
    monkeypatch.setattr(pickle, "loads", forbidden)
    for ref in ({"file": "p.npz", "transforms": "pred_grasps_cam"}, {"file": "d.npy"},
                {"file": "raw.npy"}):
        assert "pickled Python objects" in fault(ref, tmp_path).message
    # a pickled member not asked for is no fault of the file
    np.savez(tmp_path / "mixed.npz", transforms=poses(2), meta={"camera": 1})
    assert len(open_({"file": "mixed.npz", "transforms": "transforms"}, tmp_path)) == 2


# --------------------------------------------------------------------------------------
# Processes: pickled, forked


def test_rows_pickle_and_read_the_same(tmp_path):
    t = poses(BLOCK + 3)
    for kind in ("npz-compressed", "h5"):
        folder = tmp_path / kind
        folder.mkdir()
        rows = open_(save(folder, kind, {"transforms": t}), folder)
        first = rows[BLOCK + 1]
        copy = pickle.loads(pickle.dumps(rows))
        assert len(pickle.dumps(rows)) < 10_000   # the path, not the poses
        assert np.array_equal(copy[BLOCK + 1].pose, first.pose)


#: Rows a forked worker inherits (not pickled to it).
_INHERITED: dict = {}


def _row(k):
    return _INHERITED["rows"][k].pose


@pytest.mark.parametrize("kind", ("npy", "npz-compressed", "h5"))
def test_forked_workers_read_their_own_rows(tmp_path, kind):
    t = poses(3 * BLOCK)
    rows = open_(save(tmp_path, kind, {"transforms": t}), tmp_path)
    assert np.abs(rows[5].pose - t[5]).max() < 4e-15   # the parent's file is open already
    _INHERITED["rows"] = rows
    picks = [3 * BLOCK - 1, 2, BLOCK + 9, 2 * BLOCK, 7, 3 * BLOCK - 2, 1]
    try:
        with multiprocessing.get_context("fork").Pool(2) as pool:
            got = pool.map(_row, picks, chunksize=1)
    finally:
        _INHERITED.clear()
    assert all(np.abs(g - t[k]).max() < 4e-15 for g, k in zip(got, picks))
    assert np.array_equal(rows[BLOCK + 9].pose, got[2])   # and the parent's still reads


# --------------------------------------------------------------------------------------
# A million rows in bounded memory

MILLION = 1_000_000


@pytest.fixture(scope="module")
def million(tmp_path_factory) -> Path:
    """A 1,000,000-row transforms array (128 MB) as .npy, stored .npz, compressed .npz and
    HDF5, written a block at a time."""
    folder = tmp_path_factory.mktemp("million")
    t = np.tile(np.eye(4), (MILLION, 1, 1))
    t[:, :3, 3] = np.linspace(-0.1, 0.1, MILLION)[:, None]
    np.save(folder / "t.npy", t)
    np.savez(folder / "t.npz", transforms=t)
    np.savez_compressed(folder / "tc.npz", transforms=t)
    with h5py.File(folder / "t.h5", "w") as f:
        f.create_dataset("transforms", data=t, chunks=(BLOCK, 4, 4))
    return folder


@pytest.mark.parametrize("file", ["t.npy", "t.npz", "tc.npz", "t.h5"])
def test_a_million_rows_are_read_a_block_at_a_time(million, file):
    rows = open_({"file": file, "transforms": "transforms"}, million)
    assert len(rows) == MILLION
    tracemalloc.start()
    try:
        total = 0.0
        for b in range(-(-MILLION // BLOCK)):
            total += float(rows.transforms.block(b)[:, 0, 3].sum())
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert total == pytest.approx(0.0, abs=1e-6)   # every row read (an odd sum of x)
    assert peak < 4 * 2**20, peak                  # 128 MB of transforms


MEASURE = textwrap.dedent("""
    import sys
    from pathlib import Path
    from softgrasp_cli.input.arrays import open_reference
    from softgrasp_cli.input.schema import Candidate

    def peak_kib():
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1])

    rows = open_reference({"file": sys.argv[1], "transforms": "transforms"},
                          Path(sys.argv[2]), "batch.yaml")
    before = peak_kib()
    count = sum(isinstance(c, Candidate) for c in rows)
    print(count, peak_kib() - before)
""")


@pytest.mark.parametrize("file", ["t.npy", "tc.npz"])
def test_a_million_candidates_stream_in_bounded_memory(million, file):
    out = subprocess.run([sys.executable, "-c", MEASURE, file, str(million)],
                         capture_output=True, text=True, check=True)
    count, grown_kib = map(int, out.stdout.split())
    assert count == MILLION
    assert grown_kib < 32 * 1024, grown_kib   # peak resident growth, for 128 MB of poses


def open_files() -> set:
    """The files this process holds open (its file descriptors' targets)."""
    out = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            out.add(os.readlink(f"/proc/self/fd/{fd}"))
        except OSError:
            pass
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_files_are_closed_when_opened_and_when_read(tmp_path, kind):
    t = poses(BLOCK + 1)
    arrays = {"transforms": t} if kind == "npy" else {"transforms": t, "widths": np.ones(len(t))}
    ref = save(tmp_path, kind, arrays)
    path = str((tmp_path / ref["file"]).resolve())
    rows = open_(ref, tmp_path)
    assert path not in open_files()
    first = rows[BLOCK]                      # reading opens the file...
    assert path in open_files()
    assert sum(isinstance(c, Candidate) for c in rows) == len(t)
    assert path not in open_files()          # ...and reading to the end closes it
    assert np.array_equal(rows[BLOCK].pose, first.pose)
