"""Object assets: procedural shapes that ship with the code, and loading / repair / normalisation
of mesh files (:mod:`dexdata.assets.procedural`, :mod:`dexdata.assets.repair`)."""
