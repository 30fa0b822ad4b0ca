"""The MuJoCo model builder (:mod:`dexdata.physics.mujoco.model`): the Inspire hand's
``sim_floating.urdf``, a convex object and the table as one compiled model."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

mujoco = pytest.importorskip("mujoco")

from dexdata.physics import RolloutParams, SimParams  # noqa: E402
from dexdata.physics.mujoco import MujocoBackend, MujocoParams, MujocoRollout  # noqa: E402
from dexdata.physics.mujoco import model as mjm  # noqa: E402

pytestmark = pytest.mark.physics


@pytest.fixture(scope="module")
def rollout(hand_assets) -> MujocoRollout:
    return MujocoRollout(hand_assets("inspire") / "model")


def _box_parts():
    return [trimesh.creation.box((0.04, 0.04, 0.04)).vertices,
            trimesh.creation.box((0.04, 0.04, 0.04)).vertices + [0.04, 0.0, 0.0]]


def test_hand_object_and_table_compile_with_the_urdfs_shapes(rollout):
    hand = rollout.hand
    m = mjm.compile_spec(rollout.build_spec(_box_parts()), "test")
    n_hand_geoms = sum(len(link.geoms) for link in hand.links.values())
    assert m.ngeom == n_hand_geoms + 2 + 1  # the hand's collision shapes, two parts, the table
    assert m.nbody == 1 + len(hand.links) + 1  # world, one body per link, the object
    assert m.nu == len(hand.movable_joints) == 6 + len(rollout.joint_names) - 6
    assert m.opt.timestep == pytest.approx(SimParams().timestep_s / mjm.SUBSTEPS)
    hand_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] not in (0, m.body(mjm.OBJECT_NAME).id)]
    assert all(m.geom_contype[g] == 1 and m.geom_conaffinity[g] == 0 for g in hand_geoms)  # no self-collision
    assert np.all(m.geom_friction[:, 0] == RolloutParams().friction)
    assert np.all(m.body_gravcomp[1:-1] == 1.0)  # gravity off on the hand, on for the object
    assert m.body_gravcomp[m.body(mjm.OBJECT_NAME).id] == 0.0
    top = m.geom(mjm.TABLE_NAME)
    assert top.pos[2] + top.size[2] == pytest.approx(0.0)  # table top at z = 0


def test_mujoco_params_reach_every_geom_and_the_options(rollout, hand_assets):
    m = mjm.compile_spec(rollout.build_spec(_box_parts()), "test")  # the defaults
    d = MujocoParams()
    assert np.all(m.geom_condim == d.condim) and np.all(m.geom_margin == d.margin_m)
    assert np.allclose(m.geom_solref, d.solref) and np.allclose(m.geom_solimp, d.solimp)
    assert np.allclose(m.geom_friction[:, 1:], [d.torsional_friction_m, d.rolling_friction])
    assert m.opt.impratio == d.impratio and mjm.SUBSTEPS == d.substeps
    mp = MujocoParams(solref=(0.01, 1.0), solimp=(0.95, 0.99, 0.001, 0.5, 2.0), condim=6,
                      torsional_friction_m=0.03, rolling_friction=0.001, margin_m=0.0005, substeps=5, impratio=10.0)
    other = MujocoBackend(mujoco=mp).rollout_simulator(hand_assets("inspire") / "model", RolloutParams(), SimParams())
    assert other.mj == mp
    m = mjm.compile_spec(other.build_spec(_box_parts()), "test")
    assert np.all(m.geom_condim == 6) and np.allclose(m.geom_margin, 0.0005)
    assert np.allclose(m.geom_solref, mp.solref) and np.allclose(m.geom_solimp, mp.solimp)
    assert np.allclose(m.geom_friction[:, 1:], [0.03, 0.001])
    assert m.opt.impratio == 10.0 and m.opt.timestep == pytest.approx(SimParams().timestep_s / 5)
    with pytest.raises(ValueError, match="condim"):
        MujocoParams(condim=5)


def test_actuator_gains_are_the_rollout_drives(rollout):
    p = RolloutParams()
    m = mjm.compile_spec(rollout.build_spec(_box_parts()), "test")
    want = {"floating_x_joint": (p.root_stiffness_n_per_m, p.root_damping_n_s_per_m, p.root_force_limit_n),
            "floating_rz_joint": (p.root_rot_stiffness_nm_per_rad, p.root_rot_damping_nm_s_per_rad,
                                  p.root_rot_force_limit_nm),
            rollout.joint_names[-1]: (p.finger_stiffness, p.finger_damping, p.finger_force_limit)}
    for name, (kp, kv, limit) in want.items():
        a = m.actuator(name)
        assert a.gainprm[0] == pytest.approx(kp) and a.biasprm[1] == pytest.approx(-kp)
        assert a.biasprm[2] == pytest.approx(-kv)
        assert list(a.forcerange) == pytest.approx([-limit, limit])
    assert m.jnt_range[m.joint("floating_rz_joint").id][1] == pytest.approx(2 * np.pi)  # radians, not degrees


def test_object_mass_and_uniform_density_inertia():
    parts = _box_parts()  # two 4 cm cubes side by side: an 8 x 4 x 4 cm box
    com, inertia = mjm.uniform_inertia(parts, 0.1)
    assert com == pytest.approx([0.02, 0.0, 0.0], abs=1e-9)
    a, b, c = 0.08, 0.04, 0.04
    assert np.diag(inertia) == pytest.approx([0.1 * (b * b + c * c) / 12, 0.1 * (a * a + c * c) / 12,
                                              0.1 * (a * a + b * b) / 12], rel=1e-6)
    spec = mujoco.MjSpec()
    mjm.set_options(spec, SimParams())
    mjm.add_object(spec, parts, 0.1, 1.0, SimParams())
    m = spec.compile()
    assert m.body_mass[m.body(mjm.OBJECT_NAME).id] == pytest.approx(0.1)
    assert sorted(m.body_inertia[m.body(mjm.OBJECT_NAME).id]) == pytest.approx(sorted(np.diag(inertia)), rel=1e-6)


def test_malformed_urdf_names_the_file(tmp_path):
    bad = tmp_path / "sim_floating.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(ValueError, match=str(bad)):
        mjm.parse_urdf(bad)
    bad.write_text("<robot name='x'><link name='a'><collision><geometry><mesh filename='nope.obj'/></geometry>"
                   "</collision></link></robot>")
    with pytest.raises(ValueError, match=f"{bad}.*nope.obj is missing"):
        mjm.parse_urdf(bad)
    bad.write_text("<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='planar'>"
                   "<parent link='a'/><child link='b'/></joint></robot>")
    with pytest.raises(ValueError, match=f"{bad}.*'planar'"):
        mjm.parse_urdf(bad)
    with pytest.raises(FileNotFoundError, match="missing.urdf"):
        mjm.parse_urdf(tmp_path / "missing.urdf")


def test_contact_buffer_and_divergence_warnings_are_reported():
    from dexdata.physics.mujoco.rollout import warning_text

    m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body>"
                                       "</worldbody></mujoco>")
    d = mujoco.MjData(m)
    assert warning_text(d) is None
    d.warning[int(mujoco.mjtWarning.mjWARN_CONTACTFULL)].number = 1
    assert "CONTACTFULL" in warning_text(d)
