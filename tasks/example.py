"""The bundled example: make its handheld sessions, and the wrist-camera generation spec that fits them.

The spec follows the Kiwi protocol (paper, Experiments): per source demo, 8 placements of the kiwi and
the plate, each perturbed on a 3×3 grid (9), with the rest of the scene static and VAO on for the wrist
camera. Stage boundaries, first-frame object boxes and the fingers' camera-frame box come from each
session's ``ground_truth.npz`` (the example's stand-in for a person's annotation); since the demos differ
in pace, there is one spec per source demo.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from prefect import task

from schemas.generation import GenerationSpec
from tasks.caching import cached
from tasks.progress import report

EXAMPLE_DEMOS = 3
PLACEMENTS = 8
OBJECT_SHIFT_M = 0.05
TARGET_SHIFT_M = 0.03
BOX_MARGIN_M = 0.01
ABOVE_TABLE_M = 0.004
FINGER_MARGIN_M = 0.005
GENERATED_POINTS = 1024


def _sessions_exist(inputs: dict) -> bool:
    root = Path(inputs["out_dir"])
    return all((root / f"demo_{i}" / "session.json").is_file() for i in range(inputs["n_demos"]))


@task(
    name="make-example-sessions",
    **cached(holds=_sessions_exist),
)
def make_example_sessions(out_dir: str, n_demos: int = EXAMPLE_DEMOS) -> list[str]:
    """Write the bundled example's session folders ``out_dir/demo_<i>``; returns their paths."""
    from umigen.example import make_example_sessions as make

    report("make example sessions", 0, 1)
    paths = [str(p) for p in make(Path(out_dir), n_demos=n_demos)]
    report("make example sessions", 1, 1)
    return paths


def kiwi_placements(n: int = PLACEMENTS) -> list[dict[str, list[float]]]:
    """``n`` placements on a ring: the kiwi moves ``OBJECT_SHIFT_M``, the plate ``TARGET_SHIFT_M``."""
    out = []
    for k in range(n):
        a = 2 * math.pi * k / n
        out.append(
            {
                "object": [
                    round(OBJECT_SHIFT_M * math.cos(a), 4),
                    round(OBJECT_SHIFT_M * math.sin(a), 4),
                    0.0,
                ],
                "target": [
                    round(-TARGET_SHIFT_M * math.sin(a), 4),
                    round(TARGET_SHIFT_M * math.cos(a), 4),
                    0.0,
                ],
            }
        )
    return out


def _box(aabb: np.ndarray) -> list[list[float]]:
    lo, hi = aabb[0] - BOX_MARGIN_M, aabb[1] + BOX_MARGIN_M
    lo[2] = max(float(aabb[0][2]), ABOVE_TABLE_M)
    return [[round(float(v), 5) for v in lo], [round(float(v), 5) for v in hi]]


def _fingers_box_cam(session: Path) -> list[list[float]]:
    """The box (camera frame) the fingers occupy over the whole session, with a margin."""
    from umigen.example import GroundTruth
    from umigen.geometry import apply, compose, invert

    gt = GroundTruth.load(session)
    names = [str(n) for n in gt.mesh_names]
    pts = []
    for mesh in gt.meshes():
        if mesh.name.startswith("finger"):
            i = names.index(mesh.name)
            T_cam_mesh = compose(invert(gt.T_base_cam), gt.mesh_poses[:, i])
            pts.append(
                apply(T_cam_mesh, np.broadcast_to(mesh.vertices, (gt.num_frames, *mesh.vertices.shape)))
            )
    p = np.concatenate([x.reshape(-1, 3) for x in pts])
    lo, hi = p.min(axis=0) - FINGER_MARGIN_M, p.max(axis=0) + FINGER_MARGIN_M
    return [[round(float(v), 5) for v in lo], [round(float(v), 5) for v in hi]]


def example_spec(session: Path | str, dataset: str, episode_id: str, name: str = "kiwi") -> GenerationSpec:
    """The Kiwi-protocol wrist-camera spec for one ingested example session in ``dataset``."""
    from umigen.example import GroundTruth

    session = Path(session)
    gt = GroundTruth.load(session)
    stages = []
    for i, (kind, obj) in enumerate(zip(gt.stage_kinds, gt.stage_objects, strict=True)):
        stage: dict = {"kind": str(kind)}
        if str(obj) == str(gt.object_name):
            stage.update(object="object", grasp=gt.event_frame("close_end"))
        elif str(obj):
            stage["object"] = "target"
        if i + 1 < len(gt.stage_until):
            stage["until"] = int(gt.stage_until[i])
        stages.append(stage)
    return GenerationSpec.model_validate(
        {
            "name": name,
            "source": {"uri": dataset, "format": "lance", "episodes": [episode_id]},
            "rest": "static",
            "gripper_box_cam": _fingers_box_cam(session),
            "objects": [
                {"name": "object", "role": "manipulated", "bbox": _box(gt.object_aabb.copy())},
                {"name": "target", "role": "target", "bbox": _box(gt.target_aabb.copy())},
            ],
            "stages": stages,
            "placements": kiwi_placements(),
            "perturbations": {"count": 9, "spacing_m": 0.015},
            "points": GENERATED_POINTS,
            "vao": {
                "enabled": True,
                "camera": {"mount": "wrist"},
                "depth_range_m": [float(v) for v in gt.depth_range_m],
            },
        }
    )
