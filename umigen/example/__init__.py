"""The bundled example: synthetic but physically honest handheld Cloud-UMI pick-and-place recordings.

``make_example_sessions(out_dir)`` writes ``out_dir/demo_<i>/`` session folders (DESIGN.md §4.1): a
handheld gripper with a wrist L515 and a T265 lifts off its dock, picks a kiwi off the table, carries it
to a plate, sets it down and retreats. Depth and colour are ray-cast from the true camera poses with a
lidar-like noise and dropout model; each folder also holds ``ground_truth.npz`` (true poses, the scene's
meshes and their poses per frame, object boxes, stage boundaries) for tests.

Modules: ``scene`` (meshes, placements), ``rig`` (device extrinsics, fingers, L515 constants),
``trajectory`` (the motion), ``sensor`` (ray-cast depth/colour), ``record`` (files), ``ground_truth``.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

from umigen.example.ground_truth import GROUND_TRUTH_FILE, GroundTruth
from umigen.example.record import OBJECT, TARGET, TASK, Rates, record_session
from umigen.example.rig import l515_intrinsics
from umigen.example.scene import sample_layouts
from umigen.example.trajectory import plan_demonstration

__all__ = ["GROUND_TRUTH_FILE", "OBJECT", "TARGET", "TASK", "GroundTruth", "make_example_sessions"]

_FIRST_SESSION_AT = datetime(2025, 3, 14, 9, 0, 0, tzinfo=UTC)


def make_example_sessions(
    out_dir: Path,
    n_demos: int = 3,
    *,
    seed: int = 0,
    width: int = 640,
    height: int = 480,
    fps: float = 30.0,
    pose_hz: float = 200.0,
    gripper_hz: float = 50.0,
) -> list[Path]:
    """Write ``n_demos`` example sessions to ``out_dir/demo_<i>/`` and return their paths.

    The demos' kiwi and plate placements are spread over the workspace by Latin hypercube sampling
    (``seed`` and ``n_demos`` pick them); each demo's grasp tilt, pace, tremor and sensor noise come
    from ``seed`` and its index. The output is byte-identical for equal arguments. Each session folder
    is written atomically (an existing one is replaced). ``width`` × ``height`` scales the 640 × 480
    L515 intrinsics; ``fps``, ``pose_hz`` and ``gripper_hz`` are the depth, tracker and gripper rates.
    """
    if n_demos < 1:
        raise ValueError(f"n_demos must be at least 1, got {n_demos}")
    intrinsics = l515_intrinsics(width, height)
    rates = Rates(fps=fps, pose_hz=pose_hz, gripper_hz=gripper_hz)
    layout_seq, *demo_seqs = np.random.SeedSequence(seed).spawn(n_demos + 1)
    layouts = sample_layouts(n_demos, np.random.default_rng(layout_seq))
    paths = []
    for i, (layout, demo_seq) in enumerate(zip(layouts, demo_seqs, strict=True)):
        motion_rng, sensor_rng = (np.random.default_rng(s) for s in demo_seq.spawn(2))
        paths.append(
            record_session(
                Path(out_dir) / f"demo_{i}",
                session_id=f"umigen-example-seed{seed}-demo{i}",
                created_at=_FIRST_SESSION_AT + timedelta(minutes=3 * i),
                layout=layout,
                demo=plan_demonstration(layout, motion_rng),
                intrinsics=intrinsics,
                rates=rates,
                rng=sensor_rng,
            )
        )
    return paths
