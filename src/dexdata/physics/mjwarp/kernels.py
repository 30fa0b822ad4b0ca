"""The lift rollout's per-step reductions on the device (warp kernels; no host copy per step).

A rollout's clock is a device array ``clock`` = (control frame, MuJoCo step of the rollout), so
one control frame is the same sequence of launches every time (a CUDA graph can replay it).
Per world, after every MuJoCo step (the order of ``MujocoRollout.run``):

1. :func:`check_state`: a non-finite ``qpos`` / ``qvel`` / ``qacc`` (the CPU backend's
   ``mjWARN_BADQACC`` / ``_BADQPOS`` / ``_BADQVEL``) stops the world: ``unstable`` code 1;
2. :func:`reduce_contacts`: every contact of a hand link with the object within
   ``touch_distance_m`` stamps ``last_touch_step[world, link]`` with the step (touched: any stamp;
   final contact links: the stamp of the world's last step); at the first step, the deepest
   overlap per link with the object or the table (``start_depth_m``);
3. :func:`check_start`: after the first step, a link deeper than ``start_penetration_tol_m``
   stops the world (penetration at the start);
4. :func:`tick_step`.

After every control frame: :func:`end_frame` (the object's centre-of-mass speed, its maximum,
``max_object_speed_m_s`` -> ``unstable`` code 2, the key frame's centre of mass, the world's last
frame), then :func:`tick_frame`. A stopped world keeps stepping (its worlds' neighbours do) but
its observations are frozen at its stop (``stop_step``, ``final_*``).
"""

from __future__ import annotations

import warp as wp

UNSTABLE_NONE, UNSTABLE_NONFINITE, UNSTABLE_SPEED = 0, 1, 2
STOP_NONE, STOP_END, STOP_PENETRATION, STOP_UNSTABLE = 0, 1, 2, 3


@wp.kernel
def set_ctrl(clock: wp.array(dtype=int), targets: wp.array3d(dtype=float), act: wp.array(dtype=int),
             ctrl: wp.array2d(dtype=float)):
    """ctrl[w, act[j]] = targets[w, frame, j] (the frame's joint targets, model joint order)."""
    w, j = wp.tid()
    ctrl[w, act[j]] = targets[w, clock[0], j]


@wp.func
def _record(w: int, obj_body: int, xipos: wp.array2d(dtype=wp.vec3), xpos: wp.array2d(dtype=wp.vec3),
            xquat: wp.array2d(dtype=wp.quat), final_com: wp.array(dtype=wp.vec3), final_pos: wp.array(dtype=wp.vec3),
            final_quat: wp.array(dtype=wp.quat)):
    final_com[w] = xipos[w, obj_body]
    final_pos[w] = xpos[w, obj_body]
    final_quat[w] = xquat[w, obj_body]


@wp.kernel
def check_state(clock: wp.array(dtype=int), substeps: int, nq: int, nv: int, qpos: wp.array2d(dtype=float),
                qvel: wp.array2d(dtype=float), qacc: wp.array2d(dtype=float), obj_body: int,
                xipos: wp.array2d(dtype=wp.vec3), xpos: wp.array2d(dtype=wp.vec3), xquat: wp.array2d(dtype=wp.quat),
                stop: wp.array(dtype=int), stop_step: wp.array(dtype=int), frames_run: wp.array(dtype=int),
                steps_run: wp.array(dtype=int), unstable: wp.array(dtype=int), unstable_frame: wp.array(dtype=int),
                final_com: wp.array(dtype=wp.vec3), final_pos: wp.array(dtype=wp.vec3),
                final_quat: wp.array(dtype=wp.quat)):
    """Stop a world whose state became non-finite in this step (before its contacts count)."""
    w = wp.tid()
    if stop[w] != STOP_NONE:
        return
    bad = int(0)
    for k in range(nq):
        if not wp.isfinite(qpos[w, k]):
            bad = 1
    for k in range(nv):
        if not (wp.isfinite(qvel[w, k]) and wp.isfinite(qacc[w, k])):
            bad = 1
    if bad == 1:
        step = clock[1]
        stop[w] = STOP_UNSTABLE
        stop_step[w] = step - 1  # the contacts of this step are not read (the CPU backend breaks first)
        frames_run[w] = clock[0] + 1
        steps_run[w] = step // substeps + 1
        unstable[w] = UNSTABLE_NONFINITE
        unstable_frame[w] = clock[0]
        _record(w, obj_body, xipos, xpos, xquat, final_com, final_pos, final_quat)


@wp.kernel
def reduce_contacts(clock: wp.array(dtype=int), nacon: wp.array(dtype=int), naconmax: int,
                    contact_geom: wp.array(dtype=wp.vec2i), contact_dist: wp.array(dtype=float),
                    contact_world: wp.array(dtype=int), geom_role: wp.array(dtype=int), stop: wp.array(dtype=int),
                    touch_m: float, last_touch_step: wp.array2d(dtype=int), start_depth_m: wp.array2d(dtype=float)):
    """Per contact: hand link (role >= 0) with the object (-1) or the table (-2)."""
    i = wp.tid()
    if i >= wp.min(nacon[0], naconmax):
        return
    w = contact_world[i]
    if stop[w] != STOP_NONE:
        return
    g = contact_geom[i]
    if g[0] < 0 or g[1] < 0:
        return
    a = geom_role[g[0]]
    b = geom_role[g[1]]
    if a < 0:
        t = a
        a = b
        b = t
    if a < 0 or b >= 0:
        return
    d = contact_dist[i]
    step = clock[1]
    if b == -1 and d <= touch_m:
        last_touch_step[w, a] = step
    if step == 0 and (b == -1 or b == -2):
        wp.atomic_max(start_depth_m, w, a, -d)


@wp.kernel
def check_start(clock: wp.array(dtype=int), nlink: int, tol_m: float, start_depth_m: wp.array2d(dtype=float),
                obj_body: int, xipos: wp.array2d(dtype=wp.vec3), xpos: wp.array2d(dtype=wp.vec3),
                xquat: wp.array2d(dtype=wp.quat), stop: wp.array(dtype=int), stop_step: wp.array(dtype=int),
                frames_run: wp.array(dtype=int), steps_run: wp.array(dtype=int), final_com: wp.array(dtype=wp.vec3),
                final_pos: wp.array(dtype=wp.vec3), final_quat: wp.array(dtype=wp.quat)):
    """After the first step: stop a world with a link deeper than the tolerance in the object or table."""
    w = wp.tid()
    if clock[1] != 0 or stop[w] != STOP_NONE:
        return
    deep = int(0)
    for a in range(nlink):
        if start_depth_m[w, a] > tol_m:
            deep = 1
    if deep == 1:
        stop[w] = STOP_PENETRATION
        stop_step[w] = 0
        frames_run[w] = 1
        steps_run[w] = 1
        _record(w, obj_body, xipos, xpos, xquat, final_com, final_pos, final_quat)


@wp.kernel
def tick_step(clock: wp.array(dtype=int)):
    clock[1] = clock[1] + 1


@wp.kernel
def tick_frame(clock: wp.array(dtype=int)):
    clock[0] = clock[0] + 1


@wp.kernel
def end_frame(clock: wp.array(dtype=int), steps_per_frame: int, nq: int, nv: int, qpos: wp.array2d(dtype=float),
              qvel: wp.array2d(dtype=float), obj_body: int, obj_dof: int, xipos: wp.array2d(dtype=wp.vec3),
              xpos: wp.array2d(dtype=wp.vec3), xquat: wp.array2d(dtype=wp.quat), xmat: wp.array2d(dtype=wp.mat33),
              max_speed_m_s: float, key_frame: wp.array(dtype=int), last_frame: wp.array(dtype=int),
              stop: wp.array(dtype=int), stop_step: wp.array(dtype=int), frames_run: wp.array(dtype=int),
              steps_run: wp.array(dtype=int), unstable: wp.array(dtype=int), unstable_frame: wp.array(dtype=int),
              speed_seen: wp.array(dtype=float), max_speed_seen: wp.array(dtype=float),
              key_com: wp.array(dtype=wp.vec3), has_key: wp.array(dtype=int), final_com: wp.array(dtype=wp.vec3),
              final_pos: wp.array(dtype=wp.vec3), final_quat: wp.array(dtype=wp.quat)):
    """The control frame's checks (``MujocoRollout._instability``, the key frame, the last frame)."""
    w = wp.tid()
    if stop[w] != STOP_NONE:
        return
    f = clock[0]
    frames_run[w] = f + 1
    # the centre of mass's velocity: the free joint's origin velocity (world) + w x (com - origin)
    v = wp.vec3(qvel[w, obj_dof], qvel[w, obj_dof + 1], qvel[w, obj_dof + 2])
    w_local = wp.vec3(qvel[w, obj_dof + 3], qvel[w, obj_dof + 4], qvel[w, obj_dof + 5])
    v_com = v + wp.cross(xmat[w, obj_body] @ w_local, xipos[w, obj_body] - xpos[w, obj_body])
    speed = wp.length(v_com)
    finite = int(1)
    for k in range(nq):
        if not wp.isfinite(qpos[w, k]):
            finite = 0
    for k in range(nv):
        if not wp.isfinite(qvel[w, k]):
            finite = 0
    if not wp.isfinite(speed):
        finite = 0
    else:
        max_speed_seen[w] = wp.max(max_speed_seen[w], speed)
    done = int(0)
    if finite == 0:
        unstable[w] = UNSTABLE_NONFINITE
        done = STOP_UNSTABLE
    elif speed > max_speed_m_s:
        unstable[w] = UNSTABLE_SPEED
        speed_seen[w] = speed
        done = STOP_UNSTABLE
    else:
        if f == key_frame[w]:
            key_com[w] = xipos[w, obj_body]
            has_key[w] = 1
        if f == last_frame[w]:
            done = STOP_END
    if done != 0:
        stop[w] = done
        stop_step[w] = clock[1] - 1
        steps_run[w] = (f + 1) * steps_per_frame
        if done == STOP_UNSTABLE:
            unstable_frame[w] = f
        _record(w, obj_body, xipos, xpos, xquat, final_com, final_pos, final_quat)
