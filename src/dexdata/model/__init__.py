"""DexSimple: the CVAE generator of the data engine (paper section 4, appendix "Parameters for DexSimple").

- :mod:`dexdata.model.pose`: hand pose <-> the network's normalised vector (object-centred frame).
- :mod:`dexdata.model.pointnet`: PointNet encoder -> global feature f_obj and per-point features f_p.
- :mod:`dexdata.model.cvae`: the conditional VAE (encoder, decoder, sampling).
- :mod:`dexdata.model.losses`: reconstruction, KL, point-sphere SDF, contact distance, smoothness.
- :mod:`dexdata.model.data`: training sets from demonstration tables and object point clouds.
- :mod:`dexdata.model.train`: the training loop, checkpoints with provenance, training curves.
"""
