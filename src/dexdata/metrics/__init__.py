"""Grasp metrics of the DexGraspNet benchmark (Dex1B appendix): simulation success, Q1, max
penetration depth and joint-angle entropy; :func:`evaluate.evaluate_grasps` runs them all."""
