"""Object assets: procedural shapes that ship with the code, and loading / repair / normalisation
of mesh files (:mod:`dexdata.objects.procedural`, :mod:`dexdata.objects.repair`)."""
