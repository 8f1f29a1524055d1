"""The package as users install it: a wheel in a fresh venv, run from a folder outside the checkout.

An editable install reads the bundled grippers, finger meshes and defaults from the checkout,
so it cannot tell whether the wheel ships them. Here the sdist and the wheel are built from a
copy of the checkout, the wheel is installed (not editable) with its dependencies into a new
venv, and the venv's own ``softgrasp`` scores candidate files naming each bundled gripper,
run by path with the working directory and the environment free of the checkout.
"""

import json
import os
import shutil
import subprocess
import sys
import time
import venv
import zipfile
from pathlib import Path

import jsonschema
import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
OBJECT = REPO / "meshes" / "objects" / "ycb_021_bleach_cleanser.ply"
DATA = "softgrasp_cli/data/"

# Pose candidates on the bleach bottle, per bundled gripper, each holding the bottle (status
# ok, q > 0) with the gripper's own finger meshes. Object frame: z up the bottle, its thin
# side along y, centre of mass about (-0.017, 0.012, 0.100).
POSES = {
    # closing across the thin side, approaching along -x and along +x (a 4x4 matrix)
    "parallel-jaw": [
        {"id": "back-mid",
         "pose": {"position": [0.005, 0.0118, 0.10], "quaternion": [0.5, -0.5, -0.5, 0.5]},
         "width": 0.085},
        {"id": "front-mid-matrix",
         "pose": {"matrix": [[0.0, 0.0, 1.0, -0.044], [1.0, 0.0, 0.0, 0.0118],
                             [0.0, 1.0, 0.0, 0.10], [0.0, 0.0, 0.0, 1.0]]},
         "width": 0.08},
    ],
    # approaching downwards along the bottle's axis: round the body, and round the cap
    "fingertip": [
        {"id": "body",
         "pose": {"position": [-0.017, 0.012, 0.10], "quaternion": [0.0, 1.0, 0.0, 0.0]},
         "width": 0.12},
        {"id": "cap",
         "pose": {"position": [-0.017, 0.012, 0.24], "quaternion": [0.0, 1.0, 0.0, 0.0]},
         "width": 0.06},
    ],
    # the parallel jaw's back and front grasps, the hand 0.10365 m further back (its pads
    # are that far ahead of its origin)
    "franka-panda": [
        {"id": "back-mid",
         "pose": {"position": [0.10865, 0.0118, 0.10], "quaternion": [0.5, -0.5, -0.5, 0.5]},
         "width": 0.08},
        {"id": "front-mid-matrix",
         "pose": {"matrix": [[0.0, 0.0, 1.0, -0.14765], [1.0, 0.0, 0.0, 0.0118],
                             [0.0, 1.0, 0.0, 0.10], [0.0, 0.0, 0.0, 1.0]]},
         "width": 0.08},
    ],
}


def _env(bin_dir=None):
    """The caller's environment less anything that would point Python at the checkout."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("PYTHON") and k not in ("VIRTUAL_ENV", "__PYVENV_LAUNCHER__")}
    path = [p for p in env.get("PATH", os.defpath).split(os.pathsep)
            if p and not Path(p).resolve().is_relative_to(REPO)]
    env["PATH"] = os.pathsep.join(([str(bin_dir)] if bin_dir else []) + path)
    env["PYTHONNOUSERSITE"] = "1"
    return env


def _run(args, cwd, env, timeout=600):
    done = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert done.returncode == 0, (f"{' '.join(map(str, args))} exited {done.returncode}\n"
                                  f"{done.stdout[-4000:]}\n{done.stderr[-4000:]}")
    return done.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The built wheel, the venv it is installed in, and a work folder outside the checkout."""
    root = tmp_path_factory.mktemp("install")
    start = time.perf_counter()
    src = root / "src"
    # a copy, so that setuptools' build/ and egg-info neither land in nor come from the checkout
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache",
        ".hypothesis"))
    # the sdist, then the wheel from it: what the sdist lacks, the wheel lacks too
    _run([sys.executable, "-m", "build", "--outdir", root / "dist", src], cwd=root, env=_env())
    (wheel,) = (root / "dist").glob("*.whl")
    built = time.perf_counter()

    env_dir = root / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    bin_dir = env_dir / ("Scripts" if os.name == "nt" else "bin")
    # not editable; pip resolves the dependencies from the registry as it does for users
    _run([bin_dir / "python", "-m", "pip", "install", "--quiet", wheel], cwd=root,
         env=_env(bin_dir), timeout=1800)
    done = time.perf_counter()
    print(f"\ntest_install: build {built - start:.1f} s, venv and install {done - built:.1f} s")

    work = root / "work"
    work.mkdir()
    shutil.copy(OBJECT, work / OBJECT.name)
    return {"wheel": wheel, "venv": env_dir, "bin": bin_dir, "work": work, "env": _env(bin_dir)}


def _bundled_grippers(wheel):
    with zipfile.ZipFile(wheel) as z:
        return sorted(Path(n).stem for n in z.namelist()
                      if n.startswith(DATA + "grippers/") and n.endswith(".yaml"))


def _candidate_file(work, gripper):
    path = work / f"{gripper}.yaml"
    path.write_text(yaml.safe_dump({
        "version": 1,
        "object": {"mesh": OBJECT.name, "units": "m", "mass": 0.5},
        "gripper": gripper,
        "contact": {"mu": 0.8, "f_max": 15.0, "h_max": 0.001, "stiffness": 2.0e7},
        "gravity": 9.81,
        "candidates": POSES[gripper],
    }, sort_keys=False))
    return path


def test_the_wheel_holds_every_file_of_the_package_data(installed):
    with zipfile.ZipFile(installed["wheel"]) as z:
        shipped = {n[len(DATA):] for n in z.namelist() if n.startswith(DATA)}
    source = {p.relative_to(REPO / DATA).as_posix() for p in (REPO / DATA).rglob("*")
              if p.is_file() and "__pycache__" not in p.parts}
    assert source - shipped == set()
    assert "defaults.yaml" in shipped


def test_the_bundled_grippers_are_the_ones_posed_here(installed):
    # the old wheel held no gripper at all; a newly bundled one needs candidates above
    assert _bundled_grippers(installed["wheel"]) == sorted(POSES)


def test_the_venv_imports_the_installed_package_not_the_checkout(installed):
    out = _run([installed["bin"] / "python", "-c",
                "import softgrasp_cli, sys; print(softgrasp_cli.__file__); print(sys.path)"],
               cwd=installed["work"], env=installed["env"])
    where = Path(out.splitlines()[0]).resolve()
    assert where.is_relative_to(installed["venv"].resolve())
    assert not where.is_relative_to(REPO)
    assert str(REPO) not in out.splitlines()[1]


@pytest.mark.parametrize("gripper", sorted(POSES))
def test_the_installed_command_scores_each_bundled_gripper(installed, gripper):
    path = _candidate_file(installed["work"], gripper)
    out = _run([installed["bin"] / "softgrasp", "score", path.name, "--format", "json"],
               cwd=installed["work"], env=installed["env"])
    records = json.loads(out)
    assert [r["id"] for r in records] == [c["id"] for c in POSES[gripper]]
    for r in records:
        assert r["status"] == "ok", r
        assert r["q"] > 0, r
        # every finger of the gripper found its patch, so its mesh was read from the wheel
        assert all(f["contact_area"] > 0 for f in r["fingers"]), r


@pytest.mark.parametrize("gripper", sorted(POSES))
def test_the_installed_command_validates_each_bundled_gripper(installed, gripper):
    path = _candidate_file(installed["work"], gripper)
    out = _run([installed["bin"] / "softgrasp", "validate", path.name],
               cwd=installed["work"], env=installed["env"])
    assert f"{len(POSES[gripper])} candidates, 0 invalid" in out


def test_the_installed_schema_accepts_the_candidate_files(installed):
    schema = json.loads(_run([installed["bin"] / "softgrasp", "schema"],
                             cwd=installed["work"], env=installed["env"]))
    jsonschema.validators.validator_for(schema).check_schema(schema)
    for gripper in POSES:
        document = yaml.safe_load(_candidate_file(installed["work"], gripper).read_text())
        jsonschema.validate(document, schema)
