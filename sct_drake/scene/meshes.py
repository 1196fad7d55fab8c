"""Meshes Drake cannot read, converted once into a cache: a vendor's model loads as shipped.

:func:`loadable_model` returns the model file itself when it needs no conversion, else a rewritten
copy in the cache whose STL/DAE meshes point to OBJ conversions (trimesh), keyed by content.
:func:`cache_dir` is ``$SCT_DRAKE_CACHE`` if set, else ``$XDG_CACHE_HOME/sct_drake``
(``~/.cache/sct_drake``). The cache's layout: docs/design-notes.md.
"""

from __future__ import annotations

import hashlib
import logging
import os
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

from sct_drake.errors import SctDrakeError
from sct_drake.scene.scenario import split_package_uri
from sct_drake.scene.vendor_urdf import normalize

#: Mesh formats Drake's parser does not read, converted to OBJ.
CONVERTED_SUFFIXES = (".stl", ".dae")


class MeshError(SctDrakeError):
    """A mesh of a model cannot be found or read; the message names it."""


def cache_dir() -> Path:
    if os.environ.get("SCT_DRAKE_CACHE"):
        return Path(os.environ["SCT_DRAKE_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "sct_drake"


def _mesh_elements(root: ElementTree.Element):
    """(element, attribute or None for text, reference) of every mesh reference: URDF
    ``<mesh filename=...>`` and SDF ``<mesh><uri>...</uri></mesh>``."""
    for mesh in root.iter("mesh"):
        if mesh.get("filename"):
            yield mesh, "filename", mesh.get("filename")
        uri = mesh.find("uri")
        if uri is not None and uri.text:
            yield uri, None, uri.text.strip()


def _resolve(reference: str, model_path: Path, packages: dict[str, Path]) -> Path:
    package = split_package_uri(reference)
    if package is not None:
        name, rest = package
        if name not in packages:
            raise MeshError(f"{model_path}: mesh '{reference}': unknown package '{name}' (add it to robot.packages)")
        return packages[name] / rest
    if reference.startswith("file://"):
        return Path(reference[len("file://") :])
    path = Path(reference)
    return path if path.is_absolute() else model_path.parent / path


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def convert_mesh(path: Path) -> Path:
    """The OBJ conversion of an STL or DAE mesh, from the cache or made now."""
    if not path.is_file():
        raise MeshError(f"mesh not found: {path}")
    target = cache_dir() / "meshes" / f"{_sha256(path)}.obj"
    if target.is_file():
        return target
    # trimesh logs the optional steps it skips (for instance without scipy) with their tracebacks:
    # not faults of the mesh, so not shown; a mesh it cannot read still raises below.
    quiet = logging.getLogger("trimesh")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    try:
        import trimesh

        mesh = trimesh.load(str(path), force="mesh")
        if mesh.is_empty:
            raise ValueError("no triangles")
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = target.with_suffix(f".{os.getpid()}.tmp")
        # Without normals: trimesh computes vertex normals in pure Python without scipy (36 s for a
        # 56k-triangle mesh, against 0.2 s for the triangles alone); Drake and Meshcat need none.
        partial.write_text(trimesh.exchange.obj.export_obj(mesh, include_texture=False, include_normals=False))
        os.replace(partial, target)
    except MeshError:
        raise
    except Exception as error:  # trimesh and pycollada raise many kinds
        raise MeshError(f"cannot read the mesh {path}: {' '.join(str(error).split())[:200] or type(error).__name__}") from None
    finally:
        quiet.setLevel(level)
    return target


def loadable_model(
    model_path: Path,
    packages: dict[str, Path],
    *,
    collision_filters: list[list[str]] = (),
    scenario_source: str = "<scenario>",
    cut_at: tuple | None = None,
) -> Path:
    """``model_path`` itself, or a cached copy whose STL/DAE meshes are OBJ conversions and whose
    URDF is what :func:`sct_drake.scene.vendor_urdf.normalize` makes of it (``collision_filters``: the
    scenario's ``robot.collision_filters``; ``cut_at``: the arm's base link and first joint, to cut
    one arm out of a whole robot)."""
    if model_path.suffix.lower() not in (".urdf", ".sdf", ".xml"):
        return model_path
    try:
        tree = ElementTree.parse(model_path)
    except (ElementTree.ParseError, OSError):
        return model_path  # Drake's parser reports what is wrong with the file itself
    changes = normalize(tree.getroot(), collision_filters=collision_filters, source=scenario_source, cut_at=cut_at)
    references = list(_mesh_elements(tree.getroot()))
    if not changes and not any(Path(reference).suffix.lower() in CONVERTED_SUFFIXES for _, _, reference in references):
        return model_path
    digest = hashlib.sha256(model_path.read_bytes())
    if changes:  # the edits are part of what was loaded
        digest.update(repr(changes).encode() + repr([list(pair) for pair in collision_filters]).encode())
    to_convert = list(
        dict.fromkeys(
            source
            for source in (_resolve(reference, model_path, packages) for _, _, reference in references)
            if source.suffix.lower() in CONVERTED_SUFFIXES and source.is_file() and not (cache_dir() / "meshes" / f"{_sha256(source)}.obj").is_file()
        )
    )
    announced: set = set()
    for element, attribute, reference in references:
        source = _resolve(reference, model_path, packages)
        if source.suffix.lower() in CONVERTED_SUFFIXES:
            if source in to_convert and source not in announced:  # once per mesh file: say how far it is
                announced.add(source)
                sys.stderr.write(
                    f"sct-drake: converting {model_path.name}'s meshes once into the cache: {len(announced)}/{len(to_convert)} {source.name}\n"
                )
            source = convert_mesh(source)
        elif not source.is_file():
            raise MeshError(f"{model_path}: mesh not found: {reference}")
        digest.update(str(source.resolve()).encode())
        absolute = str(source.resolve())
        if attribute is None:
            element.text = absolute
        else:
            element.set(attribute, absolute)
    target = cache_dir() / "models" / digest.hexdigest() / model_path.name
    if not target.is_file():
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = target.with_name(f"{target.name}.{os.getpid()}.tmp")
        tree.write(partial, encoding="utf-8", xml_declaration=True)
        os.replace(partial, target)
    return target
