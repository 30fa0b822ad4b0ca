"""Table contracts shared by every stage: Arrow fields with their unit and description, schemas with
their name and version, validation, and a Markdown listing for the docs.

Each stage's ``schema.py`` declares its tables with these helpers; a column carries its unit and a
description in the field metadata (``unit``, ``doc``), and a schema its name and version in the table
metadata (``dexdata.schema``, ``dexdata.schema_version``), so a reader can check compatibility.
"""

from __future__ import annotations

import pyarrow as pa
import pyarrow.compute as pc

from dexdata.errors import DexdataError

VEC3 = pa.list_(pa.float64(), 3)
QUAT = pa.list_(pa.float64(), 4)
MAT3 = pa.list_(pa.float64(), 9)


def column(name: str, type_: pa.DataType, unit: str, doc: str, nullable: bool = False) -> pa.Field:
    """A field with its unit ("" when unitless) and a one-line description in its metadata."""
    return pa.field(name, type_, nullable=nullable, metadata={"unit": unit, "doc": doc})


def table_schema(name: str, version: str, fields: list[pa.Field], extra_meta: dict[str, str] | None = None) -> pa.Schema:
    """A schema named ``name`` at ``version`` (table metadata), with optional extra metadata."""
    return pa.schema(fields, metadata={"dexdata.schema": name, "dexdata.schema_version": version, **(extra_meta or {})})


def validate_table(table: pa.Table, schema: pa.Schema) -> list[str]:
    """All the ways ``table`` differs from ``schema`` (missing, extra, mistyped, nulls, NaN)."""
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
    if isinstance(rows, list):
        columns = {f.name: [r.get(f.name) for r in rows] for f in schema}
    else:
        columns = {f.name: rows[f.name] for f in schema}
    table = pa.Table.from_pydict(columns, schema=schema)
    errors = validate_table(table, schema)
    if errors:
        raise DexdataError("; ".join(errors))
    return table


def markdown(schema: pa.Schema) -> str:
    """A Markdown table of a schema's columns (name, type, unit, description)."""
    lines = ["| column | type | unit | description |", "|---|---|---|---|"]
    for f in schema:
        md = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
        null = " (nullable)" if f.nullable else ""
        doc = md.get("doc", "").replace("|", "\\|")
        lines.append(f"| `{f.name}` | {f.type}{null} | {md.get('unit', '') or '-'} | {doc} |")
    return "\n".join(lines)
