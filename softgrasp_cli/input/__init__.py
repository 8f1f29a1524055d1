"""Input: candidate files and gripper files, read, overridden and checked (docs/input.md).

``documents`` reads YAML or JSON safely, ``schema`` declares the files (and derives their
JSON Schema), ``overrides`` applies ``--set``, ``gripper`` resolves and builds grippers,
``arrays`` and ``acronym`` read planner output (array files, ACRONYM grasp files),
``manifest`` finds the files a run's arguments stand for (globs, manifests), and
``candidates`` makes the ``Job`` the pipeline scores.
"""

from ..errors import InputError
from .candidates import Checked, Job, fit, job_from_mapping, load_job
from .documents import MAX_ALIAS_NODES, MAX_BYTES, read_document, safe_load
from .gripper import GripperSpec, build_gripper, pad_shape, resolve_gripper
from .overrides import apply_overrides, key_tree
from .schema import (SUPPORTED_VERSION, Candidate, CandidateFile, ContactParams, ContactSpec,
                     GripperFile, ObjectSpec, PadSpec, candidate_schema, gripper_schema,
                     load_defaults)

__all__ = [
    "InputError", "Job", "Checked", "Candidate", "ContactSpec", "ObjectSpec", "ContactParams",
    "PadSpec",
    "GripperSpec", "GripperFile", "CandidateFile", "load_job", "job_from_mapping", "fit",
    "apply_overrides", "key_tree", "read_document", "safe_load", "load_defaults",
    "candidate_schema", "gripper_schema", "resolve_gripper", "build_gripper", "pad_shape",
    "SUPPORTED_VERSION", "MAX_BYTES", "MAX_ALIAS_NODES",
]
