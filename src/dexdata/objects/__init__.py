"""Object descriptions and their folders: mesh loading and repair (``repair``), the procedural
families (``procedural``), the config's object sources (``sources``), articulated objects
(``articulated``: families, URDF writing and reading, PartNet ingest) and the object folders the
asset stage writes (``folders``). No physics engine and no stage logic: the asset stage
(:mod:`dexdata.assets`) and the physics backends (:mod:`dexdata.physics`) both build on it.
"""
