"""Build UMIGen generation specs that reproduce DemoGen's reference runs (../shared/data/demogen)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from schemas.generation import GenerationSpec

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "demogen"

STAGE_ORDER = ("motion-1", "skill-1", "motion-2", "skill-2")


def reference(task: str) -> tuple[dict, dict[str, np.ndarray]]:
    spec = json.loads((DATA / f"{task}_spec.json").read_text())
    out = np.load(DATA / f"{task}.npz")
    return spec, {k: out[k] for k in out.files}


def demogen_spec(task: str, style: str) -> GenerationSpec:
    """The spec of DemoGen's grid run on ``task`` with replanning ``style`` (linear | stepwise)."""
    ref, out = reference(task)
    per_source = len(out["all_episode_ends"]) // ref["source"]["n_episodes"]
    return spec_for(
        task,
        style,
        ref["parsing_frames"],
        out["all_object_trans"][:per_source],
        out["all_target_trans"][:per_source],
    )


def spec_for(
    task: str, style: str, frames: dict[str, int], object_trans: np.ndarray, target_trans: np.ndarray
) -> GenerationSpec:
    """A spec doing what DemoGen does on ``task`` with stages starting at ``frames`` (DemoGen's
    ``parsing_frames``) and one placement per row of ``object_trans`` / ``target_trans`` (n, 3)."""
    ref, _ = reference(task)
    stages = []
    for i, name in enumerate(STAGE_ORDER):
        until = frames[STAGE_ORDER[i + 1]] if i + 1 < len(STAGE_ORDER) else None
        kind = "motion" if name.startswith("motion") else "skill"
        obj = {"skill-1": "object", "skill-2": "target"}.get(name)
        stages.append({"kind": kind, "object": obj, "until": until})
    boxes = ref["bboxes_first_frame"]
    objects = [
        {
            "name": role,
            "role": "manipulated" if role == "object" else "target",
            "bbox": [[b[role]["min"], b[role]["max"]] for b in boxes],
        }
        for role in ("object", "target")
    ]
    placements = [
        {"object": list(map(float, o)), "target": list(map(float, t))}
        for o, t in zip(object_trans, target_trans, strict=True)
    ]
    return GenerationSpec.model_validate(
        {
            "name": f"demogen-{task}",
            "source": {"uri": str(DATA / "source" / f"{task}.zarr"), "format": "dp3-zarr"},
            "state": {"position": [0, 3]},
            "action": {"position": [0, 3], "kind": "delta"},
            "rest": "robot",
            "objects": objects,
            "stages": stages,
            "placements": placements,
            "replan": style,
            "points": 1024,
        }
    )
