"""Per-frame segment labels of a source episode's points, computed once and shared by every variant.

A point's label names the rigid motion it follows in a generated episode:

- ``ROBOT`` moves with the robot (``R_t``): the gripper's own points and whatever it carries;
- ``STATIC`` stays put;
- ``OBJECT + k`` (``resting(k)``) moves with object ``k``'s placement ``X_k``: the object where it rests
  before it is carried (a target, or an object only pushed, rests there throughout);
- ``OBJECT + K + k`` (``released(k)``) moves with the robot's motion at object ``k``'s release,
  ``R_release``: the object set down again keeps the motion it had when the gripper let it go (in a
  place skill, the target's placement), for the rest of the episode.

``rest: robot`` (DemoGen's third-person case): everything not resting in an object box moves with the
robot, and an object joins the rest from its skill's first frame. ``rest: static`` (the wrist case): an
object is carried from its grasp to its release (its points found in its first-frame box carried along by
the end-effector), set down from its release (found in that box where the gripper left it), and the
gripper's own points are those in the camera-frame ``gripper_box_cam``, which takes precedence over every
object box (fingers closing on an object are the robot's, not the object's).

``segment_motions`` gives every segment its motion at every generated frame, and ``move_points`` moves
each point by its segment's.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from schemas.annotation import Annotation, Box
from schemas.arrays import BoolArray, F64Array, FloatArray, I8Array, IntArray
from schemas.episode import Episode
from schemas.generation import Rest
from umigen.generation.sources import SourceEpisode
from umigen.geometry import apply, invert
from umigen.segmentation.boxes import in_box

ROBOT, STATIC, OBJECT = 0, 1, 2


def resting(k: int) -> int:
    """The label of object ``k`` at rest."""
    return OBJECT + k


def released(k: int, n_objects: int) -> int:
    """The label of object ``k`` after its release, of ``n_objects`` objects."""
    return OBJECT + n_objects + k


def num_segments(n_objects: int) -> int:
    return OBJECT + 2 * n_objects


@dataclasses.dataclass(frozen=True)
class Carry:
    """Object carried by the end-effector over frames ``[start, end)`` (``end`` = the release frame, or
    the episode's length when it is never let go)."""

    start: int
    end: int

    def released_within(self, length: int) -> bool:
        return self.end < length


def carries(ann: Annotation, rest: Rest) -> dict[str, Carry]:
    """Object name → when the end-effector carries it (absent: never carried, e.g. a target or a pushed
    object). ``rest: robot``: from its first skill's start to the end (DemoGen); ``rest: static``: from
    the grasp frame (else the skill's start) to the release frame (else the end)."""
    out: dict[str, Carry] = {}
    for stage in ann.stages:
        if stage.kind != "skill":
            continue
        name = stage.skill_object
        if ann.object(name).role != "manipulated" or name in out:
            continue
        if rest == "robot":
            out[name] = Carry(stage.start, ann.length)
        elif stage.contact != "push":
            start = stage.grasp_frame if stage.grasp_frame is not None else stage.start
            end = stage.release_frame if stage.release_frame is not None else ann.length
            out[name] = Carry(start, end)
    return out


def moving_spans(ann: Annotation, name: str) -> list[tuple[int, int]]:
    """Frame ranges during which object ``name`` moves in the source without being carried: its push
    skills."""
    return [
        (s.start, s.end) for s in ann.stages if s.kind == "skill" and s.object == name and s.contact == "push"
    ]


def carried_mask(src: SourceEpisode, box_frame: int, frames: slice, box: Box) -> BoolArray:
    """(F, N) bool: which points of ``frames`` lie in ``box`` (base frame, valid at ``box_frame``) carried
    along by the end-effector from ``box_frame`` (the box is rigidly attached to the end-effector)."""
    xyz = src.episode.point_cloud[frames, :, :3].astype(np.float64)
    T_ee = src.T_base_ee
    back = T_ee[box_frame] @ invert(T_ee[frames])
    return in_box(apply(back, xyz), box)


def segment_labels(ann: Annotation, src: SourceEpisode, rest: Rest) -> I8Array:
    """(T, N) int8 labels of the source cloud's points (the module docstring's precedence: object boxes
    at rest, then released objects, then carried ones, then the gripper box)."""
    ep = src.episode
    xyz = ep.point_cloud[..., :3]
    T, N = xyz.shape[:2]
    K = len(ann.objects)
    labels = np.full((T, N), ROBOT if rest == "robot" else STATIC, dtype=np.int8)
    held = carries(ann, rest)
    for k in reversed(range(K)):
        obj = ann.objects[k]
        until = held[obj.name].start if obj.name in held else T
        labels[:until][in_box(xyz[:until], obj.box)] = resting(k)
    if rest == "static":
        for k, obj in enumerate(ann.objects):
            carry = held.get(obj.name)
            if carry is None:
                continue
            if carry.released_within(T):
                # where the gripper left it: the first-frame box carried from the grasp to the release
                back = src.T_base_ee[carry.start] @ invert(src.T_base_ee[carry.end])
                set_down = in_box(apply(back, xyz[carry.end :].astype(np.float64)), obj.box)
                labels[carry.end :][set_down] = released(k, K)
            in_hand = carried_mask(src, carry.start, slice(carry.start, carry.end), obj.box)
            labels[carry.start : carry.end][in_hand] = ROBOT
        if ann.gripper_box_cam is not None:
            labels[in_box(src.points_cam(), ann.gripper_box_cam)] = ROBOT
    labels[~real_points(ep)] = STATIC
    return labels


def real_points(ep: Episode) -> BoolArray:
    """(T, N) bool: which of ``ep``'s points are real, each frame's first ``point_count``."""
    return np.arange(ep.num_points)[None, :] < ep.point_count[:, None]


def release_frames(ann: Annotation, rest: Rest) -> list[int | None]:
    """Per object of ``ann``, in order, the frame the end-effector sets it down (None: never)."""
    held = carries(ann, rest)
    return [
        held[o.name].end if o.name in held and held[o.name].released_within(ann.length) else None
        for o in ann.objects
    ]


def segment_motions(
    robot_motion: FloatArray, object_motion: list[FloatArray], releases: list[int | None]
) -> F64Array:
    """(B, T, S, 4, 4): per frame, each segment's rigid motion in the base frame (module docstring):
    ROBOT ``robot_motion`` (B, T, 4, 4), STATIC none, object ``k`` at rest ``object_motion[k]``
    (B, 4, 4), object ``k`` set down the robot's motion at its release frame ``releases[k]``."""
    B, T = robot_motion.shape[:2]
    K = len(object_motion)
    motion = np.broadcast_to(np.eye(4), (B, T, num_segments(K), 4, 4)).copy()
    motion[:, :, ROBOT] = robot_motion
    for k, X_k in enumerate(object_motion):
        motion[:, :, resting(k)] = X_k[:, None]
        release = releases[k]
        if release is not None:
            motion[:, :, released(k, K)] = robot_motion[:, release, None]
    return motion


def move_points(
    points_base: FloatArray, labels: IntArray, segment_motion: FloatArray, out: FloatArray | None = None
) -> FloatArray:
    """(B, T, N, 3): each point ``points_base[t, n]`` ((T, N, 3), base frame) moved by its segment's
    motion ``segment_motion[b, t, labels[t, n]]`` ((B, T, S, 4, 4)), in float64, then stored in ``out``
    when given (any (B, T, N, 3) array, e.g. the xyz of float32 clouds: each point rounded once).

    One variant at a time, so what is made on the way stays the size of one episode's cloud; a motion
    with no rotation (DemoGen's placements) only adds its segment's translation."""
    B, T, S = segment_motion.shape[:3]
    out = np.empty((B, *points_base.shape)) if out is None else out
    p = points_base.astype(np.float64)
    segment_of = np.arange(T)[:, None] * S + labels  # (T, N): each point's row of the (T·S) motions
    rotated = not np.array_equal(segment_motion[..., :3, :3], np.broadcast_to(np.eye(3), (B, T, S, 3, 3)))
    for b in range(B):
        if rotated:
            motion = segment_motion[b].reshape(T * S, 4, 4)[segment_of]  # (T, N, 4, 4)
            out[b] = apply(motion, p[..., None, :])[..., 0, :]
        else:
            translation = segment_motion[b, ..., :3, 3].reshape(T * S, 3)[segment_of]  # (T, N, 3)
            np.add(p, translation, out=out[b], casting="same_kind")
    return out
