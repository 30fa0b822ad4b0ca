"""Grasp synthesis: energies over warp kernels, the annealing optimiser, the seed stage."""
