"""Arrow schemas of the asset stage's object tables (objects, rejects, stable poses).

Every table the stage writes is validated against its schema here before it is written. Columns
carry their unit and a description in the field metadata; the schema version is in the table
metadata (``dexdata.schema``) so a reader can check compatibility (helpers: :mod:`dexdata.tables`).
The hand tables are :mod:`dexdata.hands.schema`.
"""

from __future__ import annotations

import pyarrow as pa

from dexdata.tables import MAT3, QUAT, VEC3, column, markdown, table_schema, to_table, validate_table  # noqa: F401 (re-exported)

SCHEMA_VERSION = "1.1"  # 1.1: geometry check and repair record columns of objects; rejects stages source, thickness

OBJECTS = table_schema("objects", SCHEMA_VERSION, [
    column("object_id", pa.string(), "", "unique object id: <source name>-<local id>"),
    column("scale_m", pa.float64(), "m", "object radius: distance of the farthest vertex from the centre"),
    column("source_type", pa.string(), "", "procedural | mesh_dir | dexgraspnet"),
    column("source", pa.string(), "", "source file path, or procedural:<family>:<seed>"),
    column("split", pa.string(), "", "train | test, decided from the object id alone"),
    column("remeshed", pa.bool_(), "", "the mesh was voxel-remeshed to make it watertight"),
    column("mesh_path", pa.string(), "", "watertight mesh at unit radius (multiply vertices by scale_m), relative to workdir"),
    column("coacd_dir", pa.string(), "", "folder of CoACD convex parts at unit radius, relative to workdir"),
    column("num_convex_parts", pa.int32(), "", "number of CoACD parts"),
    column("points_path", pa.string(), "", "(N, 6) float32 .npy of surface points and unit normals at unit radius"),
    column("num_vertices", pa.int32(), "", "vertices of the unit mesh"),
    column("num_faces", pa.int32(), "", "faces of the unit mesh"),
    column("volume_m3", pa.float64(), "m^3", "volume at this scale"),
    column("mass_kg", pa.float64(), "kg", "mass at this scale for the configured density"),
    column("center_of_mass_obj", VEC3, "m", "centre of mass in the object frame at this scale"),
    column("inertia_obj", MAT3, "kg m^2", "inertia tensor about the centre of mass, row-major 3x3"),
    column("bbox_extent_m", VEC3, "m", "axis-aligned bounding box extents at this scale"),
    column("num_stable_poses", pa.int32(), "", "resting poses that passed the SAPIEN check"),
    # schema 1.1 (null in rows of objects prepared before it): geometry checks (thresholds: objects.min_thickness_m, objects.repair.allow_multiple_bodies)
    column("min_thickness_m", pa.float64(), "m", "smallest extent of the oriented bounding box at this scale (checked against objects.min_thickness_m)", nullable=True),
    column("num_bodies", pa.int32(), "", "separate bodies in the mesh (more than 1 only with objects.repair.allow_multiple_bodies)", nullable=True),
    column("num_source_files", pa.int32(), "", "mesh files the object is made from (0: procedural; more than 1: a multi_part sub-folder, merged)", nullable=True),
    # what the normalisation did: unit vertices = (source vertices + recentre_offset) * normalise_scale
    column("source_radius", pa.float64(), "source unit", "original size: farthest-vertex distance from the bounding-box centre of the source mesh, in its file's units", nullable=True),
    column("source_extent", VEC3, "source unit", "original axis-aligned bounding box sides of the source mesh, in its file's units", nullable=True),
    column("recentre_offset", VEC3, "source unit", "offset added to the source vertices to centre them (the bounding-box centre, negated, after repair)", nullable=True),
    column("normalise_scale", pa.float64(), "1/source unit", "factor from the recentred source mesh to unit radius", nullable=True),
    # what the repair changed (each 0 / false / empty when the source mesh was already a clean volume)
    column("source_faces", pa.int32(), "", "faces of the source mesh as loaded", nullable=True),
    column("vertices_merged", pa.int32(), "", "coincident vertices merged (including the ends of collapsed zero-length edges)", nullable=True),
    column("degenerate_faces_collapsed", pa.int32(), "", "zero-area faces removed by collapsing them (the surface stays closed)", nullable=True),
    column("faces_dropped", pa.int32(), "", "faces removed in all: degenerate, duplicate, and open fins at non-manifold edges", nullable=True),
    column("nonmanifold_edges", pa.int32(), "", "edges shared by more than two faces in the source (repaired locally)", nullable=True),
    column("nonmanifold_faces_dropped", pa.int32(), "", "faces of open fins or flaps dropped at non-manifold edges", nullable=True),
    column("faces_flipped", pa.int32(), "", "faces whose winding was reversed to make it consistent and outward", nullable=True),
    column("hole_faces_added", pa.int32(), "", "faces added to fill small holes", nullable=True),
    column("remesh_reason", pa.string(), "", "why the mesh was voxel-remeshed (empty: not remeshed)", nullable=True),
    column("decimated", pa.bool_(), "", "the mesh was decimated to objects.repair.max_faces faces", nullable=True),
])

REJECTS = table_schema("rejects", SCHEMA_VERSION, [
    column("object_id", pa.string(), "", "object id"),
    column("scale_m", pa.float64(), "m", "scale, or null when the whole object was rejected", nullable=True),
    column("source", pa.string(), "", "source file or folder path, or procedural:<family>:<seed>"),
    column("stage", pa.string(), "", "source | load | repair | coacd | points | thickness | stable_poses"),
    column("reason", pa.string(), "", "human-readable reason"),
])

STABLE_POSES = table_schema("stable_poses", SCHEMA_VERSION, [
    column("object_id", pa.string(), "", "object id"),
    column("scale_m", pa.float64(), "m", "object scale"),
    column("pose_id", pa.int32(), "", "index among the candidate poses of this (object, scale), most probable first"),
    column("quat_wxyz_table", QUAT, "", "object orientation in the table frame (z up, table top at z = 0)"),
    column("pos_table_m", VEC3, "m", "object origin in the table frame when resting"),
    column("probability", pa.float64(), "", "quasi-static probability of landing in this pose (trimesh estimate)"),
    column("sim_translation_m", pa.float64(), "m", "how far the centre of mass moved during the SAPIEN settle"),
    column("sim_rotation_deg", pa.float64(), "deg", "how far the object turned during the SAPIEN settle"),
    column("stable", pa.bool_(), "", "passed: moved and turned less than the configured limits"),
])


ALL = {"objects": OBJECTS, "rejects": REJECTS, "stable_poses": STABLE_POSES}


if __name__ == "__main__":
    for name, s in ALL.items():
        print(f"### `{name}`\n\n{markdown(s)}\n")
