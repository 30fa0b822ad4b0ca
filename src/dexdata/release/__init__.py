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
"""

from dexdata.release.schema import trajectory_frames  # noqa: F401
from dexdata.release.verify import load_release, release_info, release_manifest, verify_release  # noqa: F401
