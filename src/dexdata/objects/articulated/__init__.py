"""Articulated objects: procedural families (nothing downloaded) and a PartNet-Mobility ingest.

Both write the same folder layout (see ``docs/articulated.md``)::

    <out_dir>/
        mobility.urdf            collision-only URDF: per link <inertial> + one <collision> per convex part
        articulation.json        the metadata (interactable joint, range, closed/open values, handle)
        meshes/<link>.obj        the link's closed surface, in the link frame (metres)
        meshes/<link>/convex_NNN.obj   the link's convex collision parts, in the link frame

Frames: ``_obj`` is the object frame, which is the root link's frame: z up, z = 0 is the bottom of
the object at the closed configuration, the bounding box is centred on x = y = 0, and the
procedural families open towards +x (their front). ``_link`` is a link's URDF frame. The root link
is static: a physics backend loads it with its root fixed
(:func:`dexdata.physics.sapien.articulated.load_articulated` for SAPIEN).

Modules, by concern:
    model       the in-memory object (ArticulatedLink / Joint / Object), names of the layout, mesh helpers
    families    the procedural families: generate_articulated, articulated_specs
    writer      write_articulated (a family or an object -> a folder), write_object
    reader      read_articulation, validate_articulation, read_object (a folder -> the object);
                URDFs through dexdata.urdf, the one URDF reader
    decompose   CoacdParams, convex_decompose, decompose_links
    partnet     ingest_partnet (a PartNet-Mobility folder -> a folder)

Public API (re-exported here):
    ARTICULATED_FAMILIES, URDF_FILE, ARTICULATION_JSON, SCHEMA_VERSION
    ArticulatedLink, ArticulatedJoint, ArticulatedObject, CoacdParams
    generate_articulated(family, rng_or_seed) -> ArticulatedObject
    articulated_specs(count, families, seed) -> list[dict]
    write_articulated(spec, seed, out_dir, *, density_kg_m3) -> dict
    ingest_partnet(folder, out_dir, *, joint_name, scale, target_extent_m, decompose, ...) -> dict
    convex_decompose(mesh, params, seed) -> (list[trimesh.Trimesh], method)
    decompose_links(folder, params, seed) -> dict
    read_articulation(folder) -> dict
    validate_articulation(meta) -> list[str]
"""

from __future__ import annotations

from dexdata.objects.articulated.decompose import CoacdParams, convex_decompose, decompose_links
from dexdata.objects.articulated.families import ARTICULATED_FAMILIES, articulated_specs, generate_articulated
from dexdata.objects.articulated.model import (
    ARTICULATION_JSON, SCHEMA_VERSION, URDF_FILE, ArticulatedJoint, ArticulatedLink, ArticulatedObject,
)
from dexdata.objects.articulated.partnet import ingest_partnet
from dexdata.objects.articulated.reader import read_articulation, read_object, validate_articulation
from dexdata.objects.articulated.writer import write_articulated

__all__ = [
    "ARTICULATED_FAMILIES",
    "URDF_FILE",
    "ARTICULATION_JSON",
    "SCHEMA_VERSION",
    "ArticulatedLink",
    "ArticulatedJoint",
    "ArticulatedObject",
    "CoacdParams",
    "generate_articulated",
    "articulated_specs",
    "write_articulated",
    "ingest_partnet",
    "convex_decompose",
    "decompose_links",
    "read_articulation",
    "read_object",
    "validate_articulation",
]
