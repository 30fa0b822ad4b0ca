"""The seed stage (rules/seed.smk, rules/articulation.smk's key poses): :mod:`dexdata.seed.stage`."""
