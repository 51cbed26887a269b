"""Face names and types of a SimVascular model, in the three forms SimVascular writes them.

* ``.mdl`` (XML, SimVascular 2.x and later): ``<face id=".." name=".." type="wall|cap" />``.
* a faces CSV with the header ``ModelFaceID,name,type`` (as beside the Glenn model).
* the legacy face-name file ``<model>.vtp.facenames`` of SimVascular 1.x, a Tcl script that
  fills the array ``gPolyDataFaceNames``: ``set gPolyDataFaceNames(1) {rt_iliac}``, or, as in
  SimVascular-Tests' simple_bifurcation, ``gPolyDataFaceNames['1']='rt_iliac'``. It has no
  face types: the caps are then the planar faces (``caps``).

A face file is found beside the surface when none is given (``find_face_file``), and the
names are checked here: two faces named alike would make one cap hide the other.
"""
from __future__ import annotations

import csv
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

from rom2fmu.errors import InputError
from rom2fmu.textfile import read_text

FaceNames = dict[int, tuple[str, str]]

# gPolyDataFaceNames(1) {name} | gPolyDataFaceNames(1) name | gPolyDataFaceNames['1']='name' | ...
_LEGACY_ENTRY = re.compile(
    r"""gPolyDataFaceNames\s*[(\[]\s*['"]?\s*(\d+)\s*['"]?\s*[)\]]\s*=?\s*"""
    r"""(?:\{([^}]*)\}|'([^']*)'|"([^"]*)"|([^\s#;]+))"""
)
#: Face types SimVascular writes, and what they mean here ("inlet"/"outlet" are caps).
FACE_TYPES = {"wall": "wall", "cap": "cap", "inlet": "cap", "outlet": "cap", "": ""}


def _read_text(path: Path) -> str:
    return read_text(path, "the face-name file", "a SimVascular .mdl, .facenames or ModelFaceID,name,type CSV file")


def _read_csv(path: Path) -> FaceNames:
    rows = list(csv.DictReader(_read_text(path).splitlines()))
    faces: FaceNames = {}
    for k, row in enumerate(rows, start=2):
        try:
            fid = int(row["ModelFaceID"])
            faces[fid] = _checked(path, fid, row["name"].strip(), (row.get("type") or "").strip().lower(), faces)
        except (KeyError, ValueError, AttributeError):
            raise InputError(f"{path}: line {k}: expected columns ModelFaceID,name,type; fix that line") from None
    return faces


def _read_mdl(path: Path) -> FaceNames:
    # SimVascular writes several top-level elements (<format/>, <model>): wrap them in one root
    text = _read_text(path)
    if text.lstrip().startswith("<?xml"):
        text = text.split("?>", 1)[1]
    try:
        root = ET.fromstring(f"<mdl>{text}</mdl>")
    except ET.ParseError as err:
        raise InputError(f"{path}: not valid XML ({err}); give SimVascular's .mdl file") from None
    faces: FaceNames = {}
    for face in root.iter("face"):
        try:
            fid = int(face.attrib["id"])
            name = face.attrib["name"]
        except (KeyError, ValueError):
            raise InputError(f"{path}: a <face> element lacks a numeric id or a name; fix the .mdl") from None
        faces[fid] = _checked(path, fid, name, face.attrib.get("type", "").lower(), faces)
    return faces


def _read_legacy(path: Path) -> FaceNames:
    faces: FaceNames = {}
    for line in _read_text(path).splitlines():
        m = None if line.lstrip().startswith("#") else _LEGACY_ENTRY.search(line)  # Tcl comments
        if m:
            name = next(g for g in m.groups()[1:] if g is not None).strip()
            faces[int(m.group(1))] = _checked(path, int(m.group(1)), name, "", faces)
    return faces


def _checked(path: Path, fid: int, name: str, kind: str, faces: FaceNames) -> tuple[str, str]:
    """(name, type) of face ``fid`` after checking it against the faces read so far."""
    if not name:
        raise InputError(f"{path}: face {fid} has an empty name; name it")
    if kind not in FACE_TYPES:
        raise InputError(f"{path}: face {name!r} (id {fid}) has type {kind!r}; use 'wall' or 'cap'")
    if fid in faces:
        raise InputError(f"{path}: face id {fid} is listed twice ({faces[fid][0]!r} and {name!r}); keep one")
    same = [f for f, (n, _) in faces.items() if n == name]
    if same:
        raise InputError(
            f"{path}: faces {same[0]} and {fid} are both named {name!r}, so one cap would hide the other; "
            "give each face its own name"
        )
    return name, FACE_TYPES[kind]


def read_face_names(path: str | os.PathLike[str]) -> FaceNames:
    """Face id -> (name, type) from a ``.mdl``, a ``ModelFaceID,name,type`` CSV or a legacy
    ``.facenames`` file (type ``"wall"``, ``"cap"`` or ``""`` when the file gives none)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: face-name file not found; give the model's .mdl, its .facenames "
                         "or a ModelFaceID,name,type CSV")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        faces = _read_csv(path)
    elif suffix == ".facenames" or "gPolyDataFaceNames" in _read_text(path)[:4096]:
        faces = _read_legacy(path)
    else:
        faces = _read_mdl(path)
    if not faces:
        raise InputError(f"{path}: no faces listed; give the model's .mdl (with its <faces> section), its "
                         "legacy .facenames (gPolyDataFaceNames) or a ModelFaceID,name,type CSV")
    return faces


def find_face_file(surface_path: Path) -> Path | None:
    """A face-name file beside the surface, in this order: ``<file>.facenames`` (SimVascular 1.x),
    ``<stem>.mdl``, the folder's only ``*.mdl``, ``<stem>.csv`` or ``face_ids.csv``."""
    folder = surface_path.parent
    for candidate in (folder / f"{surface_path.name}.facenames", folder / f"{surface_path.stem}.mdl"):
        if candidate.is_file():
            return candidate
    mdl = sorted(folder.glob("*.mdl"))
    if len(mdl) == 1:
        return mdl[0]
    for candidate in (folder / f"{surface_path.stem}.csv", folder / "face_ids.csv"):
        if candidate.is_file():
            return candidate
    return None
