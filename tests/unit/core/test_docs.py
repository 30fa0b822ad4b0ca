"""The documentation names every output column and every config key."""

from dexdata.assets import schema
from dexdata.hands import schema as hand_schema
from dexdata.config import REPO_ROOT, load_schema


def test_every_table_column_is_documented():
    text = (REPO_ROOT / "docs" / "assets.md").read_text()
    for name, s in {**schema.ALL, **hand_schema.ALL}.items():
        assert f"### `{name}`" in text, name
        for field in s:
            assert f"`{field.name}`" in text, (name, field.name)


def _keys(node, prefix=""):
    for key, sub in node.get("properties", {}).items():
        yield prefix + key
        yield from _keys(sub, prefix + key + ".")


def test_every_config_key_is_documented():
    text = (REPO_ROOT / "docs" / "configuration.md").read_text()
    for key in _keys(load_schema()):
        assert f"`{key}`" in text, key


def test_every_grasp_column_is_documented():
    from dexdata.grasp.schema import grasp_schema
    from dexdata.metrics.grasps import METRIC_FIELDS

    text = (REPO_ROOT / "docs" / "grasp.md").read_text()
    for field in grasp_schema({}, METRIC_FIELDS):
        assert f"`{field.name}`" in text, field.name
