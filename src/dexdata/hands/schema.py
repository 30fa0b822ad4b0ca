"""Arrow schemas of the hand tables (``assets/hands.parquet``, ``assets/hand_rejects.parquet`` and each
hand's spheres, fit report and contact candidates). Helpers: :mod:`dexdata.tables`.
"""

from __future__ import annotations

import pyarrow as pa

from dexdata.tables import VEC3, column, markdown, table_schema, to_table, validate_table  # noqa: F401 (re-exported)

SCHEMA_VERSION = "1.0"

HANDS = table_schema("hands", SCHEMA_VERSION, [
    column("hand", pa.string(), "", "hand name (config key)"),
    column("description", pa.string(), "", "source description file"),
    column("num_dof", pa.int32(), "", "actuated joints (the optimiser's DoF, without the 6 root DoF)"),
    column("num_joints", pa.int32(), "", "movable joints including mimic joints"),
    column("num_links", pa.int32(), "", "links"),
    column("num_spheres", pa.int32(), "", "collision spheres over all links"),
    column("num_contacts", pa.int32(), "", "contact candidates over all links"),
    column("min_coverage", pa.float64(), "", "lowest per-link sphere coverage"),
    column("max_overshoot_m", pa.float64(), "m", "largest per-link 95th-percentile sphere overshoot"),
    column("license", pa.string(), "", "licence of the description and meshes"),
])

HAND_REJECTS = table_schema("hand_rejects", SCHEMA_VERSION, [
    column("hand", pa.string(), "", "hand name (config key) of a hand in hands.build that was not built"),
    column("description", pa.string(), "", "the registry entry's description, as configured"),
    column("stage", pa.string(), "", "validate: the check before any job (dexdata.hands.validate)"),
    column("reason", pa.string(), "", "every problem found, '; '-separated, each 'file: element: reason'"),
])

HAND_SPHERES = table_schema("hand_spheres", SCHEMA_VERSION, [
    column("link", pa.string(), "", "link name"),
    column("sphere_index", pa.int32(), "", "index within the link"),
    column("center_link_m", VEC3, "m", "sphere centre in the link frame"),
    column("radius_m", pa.float64(), "m", "sphere radius"),
])

HAND_FIT_REPORT = table_schema("hand_fit_report", SCHEMA_VERSION, [
    column("link", pa.string(), "", "link name"),
    column("num_spheres", pa.int32(), "", "spheres fitted"),
    column("coverage", pa.float64(), "", "share of surface samples within tolerance of the sphere union"),
    column("overshoot_p95_m", pa.float64(), "m", "95th percentile of how far sphere surfaces reach outside the link"),
    column("overshoot_max_m", pa.float64(), "m", "largest sampled overshoot"),
    column("meets_target", pa.bool_(), "", "coverage >= target and overshoot_p95 <= tolerance"),
])

HAND_CONTACTS = table_schema("hand_contacts", SCHEMA_VERSION, [
    column("link", pa.string(), "", "link name"),
    column("point_index", pa.int32(), "", "index within the link"),
    column("point_link_m", VEC3, "m", "contact candidate in the link frame"),
    column("normal_link", VEC3, "", "outward unit surface normal in the link frame"),
])


ALL = {"hands": HANDS, "hand_rejects": HAND_REJECTS, "hand_spheres": HAND_SPHERES, "hand_fit_report": HAND_FIT_REPORT, "hand_contacts": HAND_CONTACTS}


if __name__ == "__main__":
    for name, s in ALL.items():
        print(f"### `{name}`\n\n{markdown(s)}\n")
