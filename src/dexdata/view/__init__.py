"""A browser viewer of a release (docs/viewer.md): ``dexdata view <release>`` serves a three.js page
that lists the demonstrations and plays one in 3D; ``dexdata view --static`` writes the same page as
static files for a sample of demonstrations.

- :mod:`dexdata.view.index`: the release's demonstration index (built once, cached) and one
  demonstration's row read by (file, row group, row);
- :mod:`dexdata.view.scene`: link and object poses of every frame (forward kinematics) and the
  meshes as GLB;
- :mod:`dexdata.view.server`: the local HTTP server; :mod:`dexdata.view.export`: the static export;
- :mod:`dexdata.view.browser`: headless Chromium (screenshots, the page's state) for tests.
"""
