"""The robot's rigid motion at every generated frame, ``robot_motion(t)`` (a motion of the base frame):
``T'_base_ee(t) = robot_motion(t) @ T_base_ee(t)``.

- skill stage on object ``o``: ``robot_motion(t) = X_o`` (the stage replays rigidly with its object);
- motion stage: the end-effector is replanned from where the previous stage left it to where the next
  skill begins (``X_next @ T_base_ee(end - 1)``); its rotation is slerped between the two stage
  rotations, and ``robot_motion(t)`` carries each source pose onto the plan;
- a trailing motion stage (no skill after it) keeps the last stage's motion.

A first motion stage starts from the pose before the episode (``SourceEpisode.T_pre``: delta actions,
frame 0 is already one step); a source with absolute actions has none, so its frame 0 is the start
pose itself and the plan takes one step fewer.

Replanning styles, for a segment of ``N`` steps and displacement ``D``:
- ``linear``: ``N`` equal steps ``D / N`` (DemoGen's ``use_linear_interpolation``);
- ``stepwise``: DemoGen's (``demogen.py``, ``two_stage_augment``) exactly: ``int(round(|D_z|, 3) /
  0.015)`` vertical steps of 0.015 m and ``D_xy`` spread over the remaining frames, the first motion
  moving in xy first and later ones vertically first. It need not reach the goal: the vertical
  remainder is dropped, and so is the xy move when the vertical steps take every frame;
- ``stepwise-reach``: the same shape, reaching the goal: ``ceil(|D_z| / 0.015)`` equal vertical steps
  (fewer when the frames run short, leaving one for xy), xy over the rest. A job with it (or with
  ``max_step_m``) is held to a step limit on ``frame_steps`` (``job.load_job`` refuses the rest);
- ``blend``: the source's own path and pace, shifted: at each frame the source position plus the
  offset ``(1 - w) D_start + w D_goal``, with ``D_start`` how far the previous stage left the
  end-effector from the source's, ``D_goal`` how far the next skill needs it, and ``w`` the source's
  progress along its path over the stage (its arc length so far over the whole), the rotation slerped
  by ``w`` too. Where the source slows down (approaching, settling) so does the plan, and a controller
  that tracked the source's pace tracks it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from schemas.annotation import Annotation
from schemas.arrays import F64Array
from schemas.generation import ReplanStyle
from umigen.generation.sources import SourceEpisode
from umigen.geometry import rotate

Z_STEP_M = 0.015
NO_MOVE_M = 1e-9
"""Displacements below this (float noise of composed transforms) are no move."""


def stepwise_steps(D: F64Array, n: int, xy_first: bool) -> F64Array:
    """(n, 3) DemoGen's stepwise steps for displacement ``D`` (3,): rounded-to-mm ``D_z`` in whole
    ``Z_STEP_M`` steps (remainder dropped), then ``D_xy`` in equal steps over the frames left (none
    left: dropped); ``xy_first`` reverses the order."""
    steps: list[F64Array] = []
    n_xy = n
    if D[2] != 0:
        n_z = int(np.round(abs(D[2]), 3) / Z_STEP_M)
        steps += [np.array([0.0, 0.0, np.sign(D[2]) * Z_STEP_M])] * n_z
        n_xy -= n_z
    if n_xy > 0:
        steps += [np.array([D[0] / n_xy, D[1] / n_xy, 0.0])] * n_xy
    if xy_first:
        steps.reverse()
    return np.array(steps[:n]).reshape(n, 3)


def reaching_steps(D: F64Array, n: int, xy_first: bool) -> F64Array:
    """(n, 3) steps summing to ``D`` (3,) in DemoGen's stepwise shape: ``D_z`` in ``ceil(|D_z| /
    Z_STEP_M)`` equal vertical steps (at most ``n``, or ``n - 1`` when there is an xy move), ``D_xy`` in
    equal steps over the other frames (with ``D_z`` too when no frame is left for it alone)."""
    if n == 0:
        return np.zeros((0, 3))
    has_xy = math.hypot(D[0], D[1]) > NO_MOVE_M
    n_z = 0 if abs(D[2]) <= NO_MOVE_M else min(math.ceil(abs(D[2]) / Z_STEP_M - 1e-9), n - int(has_xy))
    z_steps = np.zeros((n_z, 3))
    z_steps[:, 2] = D[2] / max(n_z, 1)
    xy_steps = np.zeros((n - n_z, 3))
    xy_steps[:, :2] = D[:2] / max(n - n_z, 1)
    if n_z == 0:
        xy_steps[:, 2] = D[2] / n
    parts = [xy_steps, z_steps] if xy_first else [z_steps, xy_steps]
    return np.concatenate(parts)


def _offsets(D: F64Array, n: int, style: ReplanStyle, xy_first: bool) -> F64Array:
    """(B, n, 3) the plan's positions after each of its ``n`` steps, relative to its start, for the
    displacements ``D`` (B, 3)."""
    if style == "linear":
        return (np.arange(1, n + 1) / max(n, 1))[None, :, None] * D[:, None]
    steps = stepwise_steps if style == "stepwise" else reaching_steps
    return np.stack([np.cumsum(steps(d, n, xy_first), axis=0) for d in D])


def robot_motions(
    ann: Annotation, src: SourceEpisode, object_motion: dict[str, F64Array], style: ReplanStyle
) -> F64Array:
    """``robot_motion`` (B, T, 4, 4) for ``B`` variants whose object motions are ``object_motion[name]``
    (B, 4, 4), ``X_o`` of ``umigen.generation.variants``."""
    B = next(iter(object_motion.values())).shape[0]
    T_ee = src.T_base_ee
    motion = np.zeros((B, ann.length, 4, 4))
    prev = np.broadcast_to(np.eye(4), (B, 4, 4)).copy()
    first_motion = True
    for k, stage in enumerate(ann.stages):
        s, e = stage.start, stage.end
        if stage.kind == "skill":
            motion[:, s:e] = object_motion[stage.skill_object][:, None]
        elif k + 1 == len(ann.stages):
            motion[:, s:e] = prev[:, None]
        else:
            nxt = object_motion[ann.stages[k + 1].skill_object]
            at_start = s == 0 and src.T_pre is None  # frame 0 is the start pose itself
            before = T_ee[s - 1] if s > 0 else src.T_start
            start = (prev @ before)[:, :3, 3]
            goal = (nxt @ T_ee[e - 1])[:, :3, 3]
            n = e - s - at_start
            if style == "blend":
                frac = progress(before[:3, 3], T_ee[s:e, :3, 3])
                d_start, d_goal = start - before[:3, 3], goal - T_ee[e - 1, :3, 3]
                plan = T_ee[None, s:e, :3, 3] + (1 - frac)[None, :, None] * d_start[:, None]
                plan = plan + frac[None, :, None] * d_goal[:, None]
            else:
                plan = start[:, None] + _offsets(goal - start, n, style, xy_first=first_motion)
                if at_start:
                    plan = np.concatenate([start[:, None], plan], axis=1)
                frac = (np.arange(e - s) + 1 - at_start) / max(n, 1)
            rot = slerp(prev[:, :3, :3], nxt[:, :3, :3], frac)
            motion[:, s:e, :3, :3] = rot
            motion[:, s:e, :3, 3] = plan - rotate(motion[:, s:e], T_ee[s:e, None, :3, 3])[..., 0, :]
            motion[:, s:e, 3, 3] = 1.0
            first_motion = False
        prev = motion[:, e - 1]
    return motion


def slerp(R0: F64Array, R1: F64Array, frac: F64Array) -> F64Array:
    """(B, n, 3, 3) rotations a fraction ``frac`` (n,) of the way from ``R0`` to ``R1`` (B, 3, 3) each:
    ``R0 · exp(frac · log(R0ᵀ R1))``, what scipy's ``Slerp`` between the two computes, for every pair
    at once."""
    B, n = len(R0), len(frac)
    r0 = Rotation.from_matrix(R0)
    step = (r0.inv() * Rotation.from_matrix(R1)).as_rotvec()
    start = Rotation.from_matrix(np.repeat(R0, n, axis=0))
    turn = Rotation.from_rotvec((frac[None, :, None] * step[:, None]).reshape(-1, 3))
    return (start * turn).as_matrix().reshape(B, n, 3, 3)


def progress(before: F64Array, path: F64Array) -> F64Array:
    """(n,) how far along ``path`` (n, 3) each frame is, from ``before`` (3,): arc length so far over the
    whole, 1 at the last frame; equal steps when the path does not move."""
    steps = np.linalg.norm(np.diff(np.concatenate([before[None], path]), axis=0), axis=1)
    total = steps.sum()
    if total <= NO_MOVE_M:
        return np.arange(1, len(path) + 1) / len(path)
    w = np.minimum(np.cumsum(steps) / total, 1.0)
    w[-1] = 1.0
    return w


def frame_steps(robot_motion: F64Array, src: SourceEpisode) -> F64Array:
    """(B, T) how far (m) the end-effector moves into each frame of the ``B`` generated episodes with
    robot motions ``robot_motion`` (B, T, 4, 4): frame ``t`` from frame ``t - 1``, frame 0 from the pose
    before the episode (0 when frame 0 is the start pose itself)."""
    p = (robot_motion @ src.T_base_ee)[..., :3, 3]
    before = p[:, :1] if src.T_pre is None else np.broadcast_to(src.T_pre[:3, 3], p[:, :1].shape)
    return np.linalg.norm(np.diff(np.concatenate([before, p], axis=1), axis=1), axis=-1)


def source_steps(src: SourceEpisode) -> F64Array:
    """(T,) how far (m) the source's end-effector moves into each of its frames (``frame_steps``)."""
    return frame_steps(np.broadcast_to(np.eye(4), (1, len(src.T_base_ee), 4, 4)), src)[0]
