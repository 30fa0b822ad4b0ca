"""Names of the floating base that ``dexdata.hands.sim_urdf`` writes into ``sim_floating.urdf``
(here, without lxml, so that a physics backend reading the URDF imports no URDF writer)."""

FLOATING_BASE_LINK = "floating_base"
FLOATING_JOINT_NAMES = (
    "floating_x_joint",
    "floating_y_joint",
    "floating_z_joint",
    "floating_rx_joint",
    "floating_ry_joint",
    "floating_rz_joint",
)
