"""A small recorded dataset and a generated one (VAO on) made from the 320×240 example session, for
tests of what reads datasets (pictures, exports, queries, lineage)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import yaml

from storage import materialise
from storage.write import content_hash
from tasks.example import example_spec
from tasks.generate import load_job
from tasks.ingest import calibration_record
from umigen.calibration import IngestOptions, calibrate_session
from umigen.io.session_folder import read_session

POINTS = 512


@dataclasses.dataclass(frozen=True)
class SmallDatasets:
    recorded: str
    generated: str
    spec: Path
    source_id: str
    generated_ids: list[str]


def make_small_datasets(session: Path, root: Path, placements: int = 2) -> SmallDatasets:
    """Ingest ``session`` at ``POINTS`` points into ``root/recorded`` and generate ``placements``
    placements (no perturbation) with VAO into ``root/generated``, the spec saved as
    ``root/spec.yaml`` and named in the commit's lineage as the generate flow names it."""
    episode = calibrate_session(read_session(session, None), None, IngestOptions(points=POINTS))
    recorded = str(root / "recorded")
    materialise(
        recorded,
        [episode],
        tag="collected",
        lineage={
            "flow": "collect",
            "sessions": json.dumps([str(session)]),
            "calibrations": json.dumps({str(session): calibration_record(session, None)}),
        },
    )
    spec = example_spec(session, recorded, episode.meta.episode_id)
    spec = spec.model_copy(update={"placements": spec.placements[:placements], "points": POINTS})
    spec = spec.model_copy(update={"perturbations": spec.perturbations.model_copy(update={"count": 1})})
    spec_path = root / "spec.yaml"
    spec_path.write_text(yaml.safe_dump(spec.model_dump(mode="json", exclude_none=True), sort_keys=False))
    job = load_job(spec_path)
    generated = job.generate(0)
    out = str(root / "generated")
    materialise(
        out,
        generated,
        tag="kiwi",
        lineage={
            "flow": "generate",
            "specs": json.dumps([str(spec_path)]),
            "spec_hash": job.spec_hash,
            "source_hashes": json.dumps({episode.meta.episode_id: content_hash(episode)}),
        },
    )
    return SmallDatasets(
        recorded, out, spec_path, episode.meta.episode_id, [e.meta.episode_id for e in generated]
    )
