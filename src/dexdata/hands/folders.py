"""The hand folders the hands stage writes, as every later stage reads them (the contract between the
hands stage and its readers): ``assets/hands/<hand>/model/`` (``model.json``: the registry entry it
was built from; ``sim.urdf`` and ``sim_floating.urdf``), ``spheres/`` and ``contacts/``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dexdata.hands.model import HandModel
from dexdata.hands.registry import HandSpec, load_hand
from dexdata.io import read_json


MODEL_JSON = "model.json"


SIM_URDF = "sim.urdf"


SIM_FLOATING_URDF = "sim_floating.urdf"


SPHERES_FILE = "spheres.parquet"


FIT_REPORT_FILE = "fit_report.parquet"


FIT_REPORT_MD = "fit_report.md"


SPHERES_PNG = "spheres.png"


CONTACTS_FILE = "contacts.parquet"


def spec_from_entry(name: str, entry: dict[str, Any], base_dir: str | Path) -> HandSpec:
    return HandSpec.from_config(name, entry, base_dir=base_dir)


def load_model_dir(model_dir: str | Path) -> tuple[HandSpec, HandModel, dict[str, Any]]:
    """The spec and model a ``hand_model`` step folder was built from."""
    info = read_json(Path(model_dir) / MODEL_JSON)
    spec = spec_from_entry(info["name"], info["entry"], info["base_dir"])
    return spec, load_hand(spec), info
