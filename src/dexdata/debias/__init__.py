"""Debias: associated points of hand poses, inverse-frequency condition points, per-object allocation.

See docs/debias.md. Modules: :mod:`~dexdata.debias.associate` (heading ray, associated point),
:mod:`~dexdata.debias.frequency` (point counts, inverse-frequency sampling, proposal allocation),
:mod:`~dexdata.debias.conditions` (the one-call API a rule uses), :mod:`~dexdata.debias.report`
(before/after figures and statistics), :mod:`~dexdata.debias.schema` (the tables).
"""
