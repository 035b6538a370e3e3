"""The robot's rigid motion ``R_t`` at every generated frame: ``T'_base_ee(t) = R_t @ T_base_ee(t)``.

- skill stage on object ``o``: ``R_t = X_o`` (the stage replays rigidly with its object);
- motion stage: the end-effector is replanned from where the previous stage left it to where the next
  skill begins (``X_next @ T_base_ee(end - 1)``); its rotation is slerped between the two stage
  rotations, and ``R_t`` carries each source pose onto the plan;
- a trailing motion stage (no skill after it) keeps the last stage's motion.

Replanning styles, as DemoGen (``demogen.py``, ``two_stage_augment``) defines them for a segment of
``N`` frames and displacement ``D``:
- ``linear``: ``N`` equal steps ``D / N``;
- ``stepwise``: ``int(round(|D_z|, 3) / 0.015)`` vertical steps of 0.015 m and ``D_xy`` spread over the
  remaining frames; the first motion moves in xy first, later ones move vertically first. DemoGen
  drops the vertical remainder; here it is added to the last vertical step so the plan reaches the goal.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from schemas.annotation import Annotation
from umigen.generation.sources import SourceEpisode

Z_STEP_M = 0.015


def stepwise_positions(D: np.ndarray, n: int, xy_first: bool) -> np.ndarray:
    """(n, 3) cumulative offsets from the start for displacement ``D`` (3,), DemoGen's stepwise style:
    z in ``Z_STEP_M`` steps, then xy in equal steps (``xy_first``: the other way round). Unlike
    DemoGen, when the z steps alone would take every frame, the last frame is left for xy, so the
    plan always ends at ``D`` (DemoGen's dropped the xy move)."""
    steps: list[np.ndarray] = []
    n_z = 0
    if D[2] != 0:
        dz_rounded = np.sign(D[2]) * np.round(abs(D[2]), 3)
        n_z = min(int(abs(dz_rounded) / Z_STEP_M), n - 1 if np.any(D[:2] != 0) else n)
        z_steps = np.zeros((n_z, 3))
        z_steps[:, 2] = np.sign(D[2]) * Z_STEP_M
        if n_z:
            z_steps[-1, 2] += D[2] - n_z * np.sign(D[2]) * Z_STEP_M
        steps.append(z_steps)
    n_xy = n - n_z
    if n_xy > 0:
        xy = np.zeros((n_xy, 3))
        xy[:, :2] = D[:2] / n_xy
        steps.append(xy)
    if xy_first:
        steps.reverse()
    plan = np.concatenate(steps, axis=0) if steps else np.zeros((n, 3))
    if n_z == 0 and D[2] != 0:
        plan[:, 2] += D[2] / n
    return np.cumsum(plan, axis=0)


def _plan(start: np.ndarray, goal: np.ndarray, n: int, style: str, xy_first: bool) -> np.ndarray:
    """(B, n, 3) planned positions after each of the ``n`` frames, from ``start`` to ``goal`` (B, 3)."""
    if style == "linear":
        frac = np.arange(1, n + 1) / n
        return start[:, None] + frac[None, :, None] * (goal - start)[:, None]
    return np.stack([s + stepwise_positions(g - s, n, xy_first) for s, g in zip(start, goal, strict=True)])


def robot_motions(
    ann: Annotation,
    src: SourceEpisode,
    X: dict[str, np.ndarray],
    style: Literal["linear", "stepwise"],
) -> np.ndarray:
    """``R`` (B, T, 4, 4) for ``B`` variants whose object motions are ``X[name]`` (B, 4, 4)."""
    B = next(iter(X.values())).shape[0]
    T_ee = src.T_base_ee
    R = np.zeros((B, ann.length, 4, 4))
    prev = np.broadcast_to(np.eye(4), (B, 4, 4)).copy()
    first_motion = True
    for k, stage in enumerate(ann.stages):
        s, e = stage.start, stage.end
        if stage.kind == "skill":
            R[:, s:e] = X[stage.object][:, None]
        elif k + 1 == len(ann.stages):
            R[:, s:e] = prev[:, None]
        else:
            nxt = X[ann.stages[k + 1].object]
            before = T_ee[s - 1] if s > 0 else src.T_pre
            start = (prev @ before)[:, :3, 3]
            goal = (nxt @ T_ee[e - 1])[:, :3, 3]
            n = e - s
            plan = _plan(start, goal, n, style, xy_first=first_motion)
            frac = np.arange(1, n + 1) / n
            for b in range(B):
                ends = Rotation.from_matrix(np.stack([prev[b, :3, :3], nxt[b, :3, :3]]))
                rot = Slerp([0.0, 1.0], ends)(frac).as_matrix()
                R[b, s:e, :3, :3] = rot
                R[b, s:e, :3, 3] = plan[b] - np.einsum("nij,nj->ni", rot, T_ee[s:e, :3, 3])
            R[:, s:e, 3, 3] = 1.0
            first_motion = False
        prev = R[:, e - 1]
    return R
