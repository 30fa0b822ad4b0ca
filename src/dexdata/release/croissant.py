"""``croissant.json``: Croissant 1.1 metadata of a release (http://mlcommons.org/croissant/1.1).

One ``cr:FileObject`` per data file (with its sha256), one ``cr:FileSet`` per task/hand (the
``data/<task>/<hand>/part-*.parquet`` glob) and one ``cr:RecordSet`` per task/hand whose fields
are the release columns (``dexdata.release.schema``), each extracted from its Parquet column.
Fixed-size lists are arrays (``isArray``, ``arrayShape``: ``trajectory_by_dof`` is N_DOF x N_frames).
Paths are relative to the release folder, so the metadata travels with it; nothing in it depends
on when or where the release was built: ``datePublished`` is ``release.date_published`` or the
date of the checkout's git commit (so the same content at the same commit gives the same file).
"""

from __future__ import annotations

from typing import Any

import pyarrow as pa

CONFORMS_TO = "http://mlcommons.org/croissant/1.1"
PARQUET = "application/x-parquet"

# the standard Croissant 1.1 JSON-LD context (as the spec's example datasets write it)
CONTEXT: dict[str, Any] = {
    "@language": "en",
    "@vocab": "https://schema.org/",
    "arrayShape": "cr:arrayShape",
    "citeAs": "cr:citeAs",
    "column": "cr:column",
    "conformsTo": "dct:conformsTo",
    "containedIn": "cr:containedIn",
    "cr": "http://mlcommons.org/croissant/",
    "rai": "http://mlcommons.org/croissant/RAI/",
    "data": {"@id": "cr:data", "@type": "@json"},
    "dataType": {"@id": "cr:dataType", "@type": "@vocab"},
    "dct": "http://purl.org/dc/terms/",
    "examples": {"@id": "cr:examples", "@type": "@json"},
    "extract": "cr:extract",
    "field": "cr:field",
    "fileProperty": "cr:fileProperty",
    "fileObject": "cr:fileObject",
    "fileSet": "cr:fileSet",
    "format": "cr:format",
    "includes": "cr:includes",
    "isArray": "cr:isArray",
    "isLiveDataset": "cr:isLiveDataset",
    "jsonPath": "cr:jsonPath",
    "key": "cr:key",
    "md5": "cr:md5",
    "parentField": "cr:parentField",
    "path": "cr:path",
    "recordSet": "cr:recordSet",
    "references": "cr:references",
    "regex": "cr:regex",
    "repeated": "cr:repeated",
    "replace": "cr:replace",
    "samplingRate": "cr:samplingRate",
    "sc": "https://schema.org/",
    "separator": "cr:separator",
    "source": "cr:source",
    "subField": "cr:subField",
    "transform": "cr:transform",
}

_SCALARS = {
    pa.string(): "sc:Text", pa.float64(): "cr:Float64", pa.float32(): "cr:Float32", pa.int32(): "cr:Int32",
    pa.int64(): "cr:Int64", pa.bool_(): "sc:Boolean",
}


def _data_type(t: pa.DataType, width: int | None) -> tuple[str, list[int] | None]:
    """Croissant data type and array shape of an Arrow column type (``width``: the length of a
    variable-size list whose rows all have one length, e.g. the key joints of one hand)."""
    shape: list[int] = []
    while pa.types.is_list(t) or pa.types.is_fixed_size_list(t) or pa.types.is_large_list(t):
        if pa.types.is_fixed_size_list(t):
            shape.append(t.list_size)
        elif width is not None:
            shape.append(width)
            width = None
        else:
            shape.append(-1)
        t = t.value_type
    if t not in _SCALARS:
        raise ValueError(f"no Croissant data type for Arrow type {t}")
    return _SCALARS[t], shape or None


def croissant_metadata(name: str, version: str, description: str, licences: list[str],
                       files: dict[str, str], schemas: dict[tuple[str, str], pa.Schema],
                       joint_counts: dict[tuple[str, str], int], cite_as: str,
                       date_published: str | None = None, url: str | None = None) -> dict[str, Any]:
    """The Croissant document of a release.

    ``files``: release-relative path -> sha256 of every data file; ``schemas``: the Arrow schema
    of each (task, hand)'s data files; ``joint_counts``: the key-pose width of each (task, hand).
    """
    distribution: list[dict[str, Any]] = []
    record_sets: list[dict[str, Any]] = []
    for (task, hand), schema in sorted(schemas.items()):
        prefix = f"data/{task}/{hand}/"
        parts = sorted(p for p in files if p.startswith(prefix) and p.endswith(".parquet"))
        for p in parts:
            distribution.append({"@type": "cr:FileObject", "@id": p, "name": p, "contentUrl": p,
                                 "encodingFormat": PARQUET, "sha256": files[p]})
        set_id = f"{task}-{hand}-files"
        distribution.append({"@type": "cr:FileSet", "@id": set_id, "name": set_id,
                             "description": f"the {task} demonstrations of the {hand} hand",
                             "encodingFormat": PARQUET, "includes": f"{prefix}part-*.parquet"})
        fields = []
        for f in schema:
            dtype, shape = _data_type(f.type, joint_counts.get((task, hand)) if f.name == "key_joint_pos_rad" else None)
            meta = f.metadata or {}
            doc = meta.get(b"doc", b"").decode()
            unit = meta.get(b"unit", b"").decode()
            field: dict[str, Any] = {
                "@type": "cr:Field", "@id": f"{task}/{hand}/{f.name}", "name": f.name,
                "description": f"{doc} [{unit}]" if unit else doc, "dataType": dtype,
                "source": {"fileSet": {"@id": set_id}, "extract": {"column": f.name}},
            }
            if shape:
                field["isArray"] = True
                field["arrayShape"] = ",".join(str(d) for d in shape)
            fields.append(field)
        record_sets.append({"@type": "cr:RecordSet", "@id": f"{task}/{hand}", "name": f"{task}/{hand}",
                            "description": f"one record per {task} demonstration of the {hand} hand",
                            "key": {"@id": f"{task}/{hand}/demo_id"}, "field": fields})
    doc: dict[str, Any] = {
        "@context": CONTEXT, "@type": "sc:Dataset", "conformsTo": CONFORMS_TO, "name": name,
        "description": description, "version": version, "license": licences,
        "keywords": ["robotics", "dexterous manipulation", "grasping", "articulation", "demonstrations"],
        "creator": {"@type": "sc:Organization", "name": "dexdata"},
        "isAccessibleForFree": True, "citeAs": cite_as,
        "distribution": distribution, "recordSet": record_sets,
    }
    if date_published:
        doc["datePublished"] = date_published
    if url:
        doc["url"] = url
    return doc
