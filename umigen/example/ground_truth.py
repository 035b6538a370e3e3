"""What really happened in an example session, kept beside it as ``<session>/ground_truth.npz``.

Arrays (F depth frames, M meshes; poses ``T_a_b`` (4, 4) float64 with ``p_a = T_a_b @ p_b``; metres, s):

==========================  ===============  ====================================================
key                         shape            meaning
==========================  ===============  ====================================================
``frame_timestamps_s``      (F,)             depth frame times, equal to ``frames.csv``
``T_odom_tracker``          (F, 4, 4)        true tracker pose at each depth frame
``T_base_ee``               (F, 4, 4)        true TCP pose at each depth frame (eq. 3)
``T_base_cam``              (F, 4, 4)        true depth camera pose at each depth frame
``gripper_width_m``         (F,)             true finger opening at each depth frame
``T_tracker_cam``           (4, 4)           as in ``calibration.yaml``; likewise ``T_base_odom``,
                                             ``T_tracker_ee``, ``depth_range_m`` (2,)
``T_ee_cam``                (4, 4)           ``T_tracker_ee^-1 @ T_tracker_cam``
``K``                       (3, 3)           depth intrinsics; ``image_size`` (2,) = [W, H]
``depth_scale``             ()               metres per depth unit
``mesh_names``              (M,) str         table, plate, kiwi, finger_left, finger_right
``mesh_colors``             (M, 3)           albedo in [0, 1]
``mesh_vertices``           (V, 3)           every mesh's vertices in its own frame, concatenated
``mesh_vertex_offsets``     (M + 1,)         mesh ``i`` owns rows ``[off[i], off[i + 1])``
``mesh_triangles``          (Tr, 3) int32    vertex indices local to each mesh, concatenated
``mesh_triangle_offsets``   (M + 1,)         as for vertices
``mesh_poses``              (F, M, 4, 4)     ``T_base_mesh`` of every mesh at every depth frame
``object_name``             () str           the manipulated object (``kiwi``); ``target_name``
``T_base_object``           (F, 4, 4)        its pose at each depth frame; ``T_base_target`` (4, 4)
``object_aabb``             (2, 3)           tight axis-aligned box [min, max] at frame 0, base;
                                             ``target_aabb`` likewise
``event_names``             (E,) str         dock leave, pregrasp, close/open start/end, …
``event_times_s``           (E,)             when each happens
``event_frames``            (E,)             first depth frame at or after it (F if none)
``stage_kinds``             (S,) str         DemoGen segmentation: motion, skill, motion, skill
``stage_objects``           (S,) str         the skill's object ('' for motion)
``stage_until``             (S,) int         half-open frame ends; the last is F
==========================  ===============  ====================================================

The npz is written with fixed zip timestamps, so equal arrays give byte-identical files.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import open3d as o3d

from umigen.example.scene import Mesh, raycasting_scene

GROUND_TRUTH_FILE = "ground_truth.npz"


@dataclass(frozen=True)
class GroundTruth:
    """The arrays of ``ground_truth.npz`` (see the module docstring for shapes and meanings)."""

    frame_timestamps_s: np.ndarray
    T_odom_tracker: np.ndarray
    T_base_ee: np.ndarray
    T_base_cam: np.ndarray
    gripper_width_m: np.ndarray
    T_tracker_cam: np.ndarray
    T_base_odom: np.ndarray
    T_tracker_ee: np.ndarray
    T_ee_cam: np.ndarray
    depth_range_m: np.ndarray
    K: np.ndarray
    image_size: np.ndarray
    depth_scale: np.ndarray
    mesh_names: np.ndarray
    mesh_colors: np.ndarray
    mesh_vertices: np.ndarray
    mesh_vertex_offsets: np.ndarray
    mesh_triangles: np.ndarray
    mesh_triangle_offsets: np.ndarray
    mesh_poses: np.ndarray
    object_name: np.ndarray
    target_name: np.ndarray
    T_base_object: np.ndarray
    T_base_target: np.ndarray
    object_aabb: np.ndarray
    target_aabb: np.ndarray
    event_names: np.ndarray
    event_times_s: np.ndarray
    event_frames: np.ndarray
    stage_kinds: np.ndarray
    stage_objects: np.ndarray
    stage_until: np.ndarray

    @property
    def num_frames(self) -> int:
        return len(self.frame_timestamps_s)

    def meshes(self) -> list[Mesh]:
        """The scene's meshes, each in its own frame (pose them with ``mesh_poses``)."""
        v_off, t_off = self.mesh_vertex_offsets, self.mesh_triangle_offsets
        return [
            Mesh(
                name=str(name),
                vertices=self.mesh_vertices[v_off[i] : v_off[i + 1]],
                triangles=self.mesh_triangles[t_off[i] : t_off[i + 1]],
                color=(float(r), float(g), float(b)),
            )
            for i, (name, (r, g, b)) in enumerate(zip(self.mesh_names, self.mesh_colors, strict=True))
        ]

    def scene_at(self, frame: int) -> o3d.t.geometry.RaycastingScene:
        """The true surfaces at depth frame ``frame`` in the base frame (geometry id i = ``mesh_names[i]``),
        e.g. for ``compute_distance`` of recovered points."""
        return raycasting_scene(self.meshes(), self.mesh_poses[frame])

    def event_frame(self, name: str) -> int:
        """The first depth frame at or after event ``name`` (e.g. ``close_start``, ``open_end``)."""
        return int(self.event_frames[list(self.event_names).index(name)])

    def save(self, path: Path) -> None:
        """Write a deflated npz with fixed zip timestamps, so equal arrays give equal bytes."""
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for f in fields(self):
                info = zipfile.ZipInfo(f"{f.name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                with zf.open(info, "w") as out:
                    np.lib.format.write_array(out, np.asarray(getattr(self, f.name)), allow_pickle=False)

    @classmethod
    def load(cls, path: Path) -> GroundTruth:
        """Read ``ground_truth.npz`` (a session folder is accepted too)."""
        path = Path(path)
        if path.is_dir():
            path = path / GROUND_TRUTH_FILE
        with np.load(path, allow_pickle=False) as data:
            return cls(**{f.name: data[f.name] for f in fields(cls)})
