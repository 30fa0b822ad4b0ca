"""Versioned releases of the dataset (docs/release.md).

- :mod:`dexdata.release.schema`: the columns of a release's demonstration files (format 2.x:
  the trajectory per DoF); ``trajectory_frames`` reads any release's trajectories as frames.
- :mod:`dexdata.release.stage`: gather the demonstrations, write ``<root>/<name>/<version>/``
  (data, meta/info.json, meta/manifest.json, README.md, croissant.json, report.html), refuse to
  change a published version.
- :mod:`dexdata.release.croissant`: the Croissant 1.1 metadata; :mod:`dexdata.release.report`:
  report.html; :mod:`dexdata.release.card`: README.md (licences, fields, citation).
- :mod:`dexdata.release.provenance`: the manifest's versions, code and input hashes, platform.
- :mod:`dexdata.release.checksums`: sha256 of files, the content digest, ``SHA256SUMS``.
- :mod:`dexdata.release.verify`: ``verify_release`` (checksums and schema), ``release_info``,
  ``release_manifest``, ``load_release`` (verifies what it reads).

The names below load on first access (PEP 562, as :mod:`dexdata.physics` does): the Snakefile
reads ``dexdata.release.__main__``'s command declaration when it loads, and the schema's
simulator columns import the physics tasks (torch), which a Snakemake start should not pay for.
"""

from __future__ import annotations

from dexdata.lazy import lazy_names

# name -> the module that defines it, imported on the name's first access
LAZY: dict[str, str] = {
    "trajectory_frames": "dexdata.release.schema",
    **dict.fromkeys(("load_release", "release_info", "release_manifest", "verify_release"), "dexdata.release.verify"),
}


__getattr__, __dir__ = lazy_names(__name__, LAZY, globals())


__all__ = sorted(LAZY)
