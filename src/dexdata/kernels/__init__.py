"""Differentiable grasp energies as warp kernels, called on torch tensors (CPU or CUDA).

One module per energy, each with its ``@wp.func`` helpers, kernels and one torch-differentiable
host wrapper (a ``torch.autograd.Function`` whose forward launches the kernel on the tensors'
device and saves the analytic gradient the kernel computed; ``wp.Tape`` belongs to the optimiser):

* :func:`sphere_penetration` (E_sdf) and :func:`sphere_sdf` -- :mod:`.penetration`
* :func:`surface_contact` (E_dis, contact normals) -- :mod:`.contact`
* :func:`self_penetration` (E_s) and :func:`nonadjacent_sphere_pairs` -- :mod:`.self_penetration`
* :func:`joint_limit_violation` (E_j) -- :mod:`.joint_limits`
* :class:`MeshBank` -- the meshes, built once, passed to kernels by id -- :mod:`.meshes`

The device is always that of the input tensors; nothing here sets warp's kernel cache (call
:func:`dexdata.kernels_setup.init_warp` first). All values are float32, metres, world frame.
"""

from dexdata.kernels.contact import surface_contact
from dexdata.kernels.joint_limits import joint_limit_violation
from dexdata.kernels.meshes import MeshBank
from dexdata.kernels.penetration import sphere_penetration, sphere_sdf
from dexdata.kernels.self_penetration import nonadjacent_sphere_pairs, self_penetration

__all__ = [
    "MeshBank",
    "joint_limit_violation",
    "nonadjacent_sphere_pairs",
    "self_penetration",
    "sphere_penetration",
    "sphere_sdf",
    "surface_contact",
]
