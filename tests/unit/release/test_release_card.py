"""The dataset card (dexdata.release.card): licence terms per hand and for the whole release, the
field descriptions from the release schema, a complete BibTeX entry, and what Hugging Face
`datasets` reads from it (DatasetInfo license, citation, description)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from _release_inputs import build, make_inputs
from dexdata.config import load_config
from dexdata.release import schema as rel_schema
from dexdata.release.card import classify_licence, licence_parts, licence_section, overall


def test_the_configured_hand_licences_are_classified():
    registry = load_config()["hands"]["registry"]
    inspire = classify_licence(registry["inspire"]["license"])
    assert (inspire.spdx, inspire.hf, inspire.rank) == ("CC-BY-NC-SA-4.0", "cc-by-nc-sa-4.0", 2)
    assert "non-commercial" in inspire.summary
    ability = classify_licence(registry["ability"]["license"])
    assert (ability.spdx, ability.hf, ability.rank) == (None, "unknown", 3) and "no licence file" in ability.summary
    assert classify_licence(registry["shadow"]["license"]).hf == "apache-2.0"
    assert classify_licence(registry["allegro"]["license"]).spdx == "BSD-2-Clause"
    assert classify_licence(registry["leap"]["license"]).hf == "mit"
    assert classify_licence("CC BY-SA 4.0").rank == 1 and classify_licence("proprietary, ask us").rank == 3
    assert classify_licence("").rank == 3
    # the strictest part decides; a mesh source whose terms are not recorded counts as no licence
    lic = {h: registry[h]["license"] for h in ("shadow", "inspire")}
    assert overall(licence_parts(lic))[0] == "cc-by-nc-sa-4.0"
    assert overall(licence_parts(lic, hands=["shadow"]))[0] == "apache-2.0"
    assert overall(licence_parts(lic, [{"type": "mesh_dir", "name": "mine"}], ["shadow"]))[0] == "unknown"
    section = "\n".join(licence_section(lic, [], ["lift/shadow", "lift/inspire"]))
    assert "Commercial use: the terms of `lift-shadow` allow it; the other configs' do not." in section


@pytest.fixture
def rel(tmp_path) -> Path:
    return Path(build(tmp_path, make_inputs(tmp_path), url="https://example.org/d", date_published="2026-12-01")["path"])


def _front(text: str) -> dict:
    return yaml.safe_load(text.split("---\n")[1])


def test_the_card_states_the_licences_fields_and_a_complete_citation(rel):
    text = (rel / "README.md").read_text()
    front = _front(text)
    assert front["license"] == "unknown"  # ability's "see vendor" is no recognised licence: the strictest
    licence = text[text.index("## Licence"):text.index("## Fields")]
    assert "| inspire hand model | CC BY-NC-SA 4.0 | non-commercial:" in licence
    assert "| ability hand model | see vendor | no licence:" in licence
    assert "- `lift-inspire` (cc-by-nc-sa-4.0)" in licence
    assert "Commercial use: no config's terms allow it." in licence
    fields = text[text.index("## Fields"):text.index("## Citation")]
    schema = rel_schema.release_schema("inspire", ["j1", "j2"], list("xyzabc") + ["j1", "j2"], 5)
    for f in schema:  # every column, with its doc from the schema module
        row = next(line for line in fields.splitlines() if line.startswith(f"| `{f.name}` |"))
        assert f.metadata[b"doc"].decode().replace("|", "\\|") in row, f.name
    assert "- `lift/inspire`: trajectory_by_dof 8 x 5 (x, y, z, a, b, c, j1, j2); key_joint_pos_rad 2" in fields
    assert "| `trajectory_by_dof` | `fixed_size_list<fixed_size_list<float>[N_frames]>[N_DOF]` |" in fields
    assert "stored joint-major" in fields
    bib = re.search(r"```bibtex\n(.*?)\n```", text, re.S).group(1)
    entry = dict(re.findall(r"^\s+(\w+) = \{(.*)\},?$", bib, re.M))
    assert entry["year"] == "2026" and entry["url"] == "https://example.org/d" and entry["version"] == "0.1.0"
    manifest = json.loads((rel / "meta" / "manifest.json").read_text())
    assert manifest["content_sha256"] in entry["note"] and manifest["citation"] == bib
    assert manifest["licences"]["terms"]["inspire hand model"]["huggingface"] == "cc-by-nc-sa-4.0"
    assert json.loads((rel / "croissant.json").read_text())["citeAs"] == bib


def test_hugging_face_datasets_reads_licence_citation_and_description(rel, tmp_path):
    datasets = pytest.importorskip("datasets")
    ds = datasets.load_dataset(str(rel), "lift-inspire", split="full", cache_dir=str(tmp_path / "hf-cache"))
    manifest = json.loads((rel / "meta" / "manifest.json").read_text())
    assert ds.num_rows == 8
    assert "CC BY-NC-SA 4.0" in ds.info.license and "non-commercial" in ds.info.license
    assert "see vendor" not in ds.info.license  # a config carries only its own hand's terms
    assert ds.info.citation == manifest["citation"] and "year = {2026}" in ds.info.citation
    assert ds.info.description.startswith("Dexterous-hand demonstrations") and "lift/inspire" in ds.info.description
    assert ds.info.homepage == "https://example.org/d"
    default = datasets.load_dataset(str(rel), split="full", cache_dir=str(tmp_path / "hf-cache"))
    assert "no licence" in default.info.license and default.num_rows == 6
