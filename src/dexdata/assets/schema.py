"""Arrow schemas of the asset stage's tables (objects, rejects, stable poses, hands).

Every table the stage writes is validated against its schema here before it is written.
Columns carry their unit and a description in the field metadata; the schema version is in the
table metadata (``dexdata.schema``) so a reader can check compatibility.
"""

from __future__ import annotations

import pyarrow as pa

SCHEMA_VERSION = "1.0"


def _f(name: str, type_: pa.DataType, unit: str, doc: str, nullable: bool = False) -> pa.Field:
    return pa.field(name, type_, nullable=nullable, metadata={"unit": unit, "doc": doc})


def _schema(name: str, fields: list[pa.Field]) -> pa.Schema:
    return pa.schema(fields, metadata={"dexdata.schema": name, "dexdata.schema_version": SCHEMA_VERSION})


VEC3 = pa.list_(pa.float64(), 3)
QUAT = pa.list_(pa.float64(), 4)
MAT3 = pa.list_(pa.float64(), 9)

OBJECTS = _schema("objects", [
    _f("object_id", pa.string(), "", "unique object id: <source name>-<local id>"),
    _f("scale_m", pa.float64(), "m", "object radius: distance of the farthest vertex from the centre"),
    _f("source_type", pa.string(), "", "procedural | mesh_dir | dexgraspnet"),
    _f("source", pa.string(), "", "source file path, or procedural:<family>:<seed>"),
    _f("split", pa.string(), "", "train | test, decided from the object id alone"),
    _f("remeshed", pa.bool_(), "", "the mesh was voxel-remeshed to make it watertight"),
    _f("mesh_path", pa.string(), "", "watertight mesh at unit radius (multiply vertices by scale_m), relative to workdir"),
    _f("coacd_dir", pa.string(), "", "folder of CoACD convex parts at unit radius, relative to workdir"),
    _f("num_convex_parts", pa.int32(), "", "number of CoACD parts"),
    _f("points_path", pa.string(), "", "(N, 6) float32 .npy of surface points and unit normals at unit radius"),
    _f("num_vertices", pa.int32(), "", "vertices of the unit mesh"),
    _f("num_faces", pa.int32(), "", "faces of the unit mesh"),
    _f("volume_m3", pa.float64(), "m^3", "volume at this scale"),
    _f("mass_kg", pa.float64(), "kg", "mass at this scale for the configured density"),
    _f("center_of_mass_obj", VEC3, "m", "centre of mass in the object frame at this scale"),
    _f("inertia_obj", MAT3, "kg m^2", "inertia tensor about the centre of mass, row-major 3x3"),
    _f("bbox_extent_m", VEC3, "m", "axis-aligned bounding box extents at this scale"),
    _f("num_stable_poses", pa.int32(), "", "resting poses that passed the SAPIEN check"),
])

REJECTS = _schema("rejects", [
    _f("object_id", pa.string(), "", "object id"),
    _f("scale_m", pa.float64(), "m", "scale, or null when the whole object was rejected", nullable=True),
    _f("source", pa.string(), "", "source file path, or procedural:<family>:<seed>"),
    _f("stage", pa.string(), "", "load | repair | coacd | points | stable_poses"),
    _f("reason", pa.string(), "", "human-readable reason"),
])

STABLE_POSES = _schema("stable_poses", [
    _f("object_id", pa.string(), "", "object id"),
    _f("scale_m", pa.float64(), "m", "object scale"),
    _f("pose_id", pa.int32(), "", "index among the candidate poses of this (object, scale), most probable first"),
    _f("quat_wxyz_table", QUAT, "", "object orientation in the table frame (z up, table top at z = 0)"),
    _f("pos_table_m", VEC3, "m", "object origin in the table frame when resting"),
    _f("probability", pa.float64(), "", "quasi-static probability of landing in this pose (trimesh estimate)"),
    _f("sim_translation_m", pa.float64(), "m", "how far the centre of mass moved during the SAPIEN settle"),
    _f("sim_rotation_deg", pa.float64(), "deg", "how far the object turned during the SAPIEN settle"),
    _f("stable", pa.bool_(), "", "passed: moved and turned less than the configured limits"),
])

HANDS = _schema("hands", [
    _f("hand", pa.string(), "", "hand name (config key)"),
    _f("description", pa.string(), "", "source description file"),
    _f("num_dof", pa.int32(), "", "actuated joints (the optimiser's DoF, without the 6 root DoF)"),
    _f("num_joints", pa.int32(), "", "movable joints including mimic joints"),
    _f("num_links", pa.int32(), "", "links"),
    _f("num_spheres", pa.int32(), "", "collision spheres over all links"),
    _f("num_contacts", pa.int32(), "", "contact candidates over all links"),
    _f("min_coverage", pa.float64(), "", "lowest per-link sphere coverage"),
    _f("max_overshoot_m", pa.float64(), "m", "largest per-link 95th-percentile sphere overshoot"),
    _f("license", pa.string(), "", "licence of the description and meshes"),
])

HAND_SPHERES = _schema("hand_spheres", [
    _f("link", pa.string(), "", "link name"),
    _f("sphere_index", pa.int32(), "", "index within the link"),
    _f("center_link_m", VEC3, "m", "sphere centre in the link frame"),
    _f("radius_m", pa.float64(), "m", "sphere radius"),
])

HAND_FIT_REPORT = _schema("hand_fit_report", [
    _f("link", pa.string(), "", "link name"),
    _f("num_spheres", pa.int32(), "", "spheres fitted"),
    _f("coverage", pa.float64(), "", "share of surface samples within tolerance of the sphere union"),
    _f("overshoot_p95_m", pa.float64(), "m", "95th percentile of how far sphere surfaces reach outside the link"),
    _f("overshoot_max_m", pa.float64(), "m", "largest sampled overshoot"),
    _f("meets_target", pa.bool_(), "", "coverage >= target and overshoot_p95 <= tolerance"),
])

HAND_CONTACTS = _schema("hand_contacts", [
    _f("link", pa.string(), "", "link name"),
    _f("point_index", pa.int32(), "", "index within the link"),
    _f("point_link_m", VEC3, "m", "contact candidate in the link frame"),
    _f("normal_link", VEC3, "", "outward unit surface normal in the link frame"),
])


def validate_table(table: pa.Table, schema: pa.Schema) -> list[str]:
    """All the ways ``table`` differs from ``schema`` (missing, extra, mistyped, nulls, NaN)."""
    import pyarrow.compute as pc

    errors: list[str] = []
    name = schema.metadata.get(b"dexdata.schema", b"?").decode()
    have = set(table.schema.names)
    want = set(schema.names)
    errors += [f"{name}: missing column {c!r}" for c in schema.names if c not in have]
    errors += [f"{name}: unexpected column {c!r}" for c in table.schema.names if c not in want]
    for field in schema:
        if field.name not in have:
            continue
        col = table.column(field.name)
        if not col.type.equals(field.type):
            errors.append(f"{name}: column {field.name!r} has type {col.type}, expected {field.type}")
            continue
        if not field.nullable and col.null_count:
            errors.append(f"{name}: column {field.name!r} has {col.null_count} null(s)")
        if pa.types.is_floating(field.type) and len(col):
            nans = pc.sum(pc.is_nan(col)).as_py() or 0
            if nans:
                errors.append(f"{name}: column {field.name!r} has {nans} NaN(s)")
    return errors


def to_table(rows: list[dict] | dict[str, list], schema: pa.Schema) -> pa.Table:
    """Build a table from rows (or columns) in the schema's column order, then validate it."""
    from dexdata.errors import DexdataError

    if isinstance(rows, list):
        columns = {f.name: [r.get(f.name) for r in rows] for f in schema}
    else:
        columns = {f.name: rows[f.name] for f in schema}
    table = pa.Table.from_pydict(columns, schema=schema)
    errors = validate_table(table, schema)
    if errors:
        raise DexdataError("; ".join(errors))
    return table


ALL = {
    "objects": OBJECTS, "rejects": REJECTS, "stable_poses": STABLE_POSES, "hands": HANDS,
    "hand_spheres": HAND_SPHERES, "hand_fit_report": HAND_FIT_REPORT, "hand_contacts": HAND_CONTACTS,
}


def markdown(schema: pa.Schema) -> str:
    """A Markdown table of a schema's columns (name, type, unit, description)."""
    lines = ["| column | type | unit | description |", "|---|---|---|---|"]
    for f in schema:
        md = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
        null = " (nullable)" if f.nullable else ""
        doc = md.get("doc", "").replace("|", "\\|")
        lines.append(f"| `{f.name}` | {f.type}{null} | {md.get('unit', '') or '-'} | {doc} |")
    return "\n".join(lines)


if __name__ == "__main__":
    for name, s in ALL.items():
        print(f"### `{name}`\n\n{markdown(s)}\n")
