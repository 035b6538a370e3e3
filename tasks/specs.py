"""Generation specs written by flows: a template applied to a dataset's recorded episodes."""

from __future__ import annotations

from pathlib import Path

import yaml

from schemas.generation import GenerationSpec, SourceSpec


def spec_for(template: Path, dataset: str, episode_ids: list[str]) -> GenerationSpec:
    """``template`` with its source set to ``episode_ids`` of the Lance dataset ``dataset``."""
    from umigen.generation.job import read_spec

    spec = read_spec(template)
    source = SourceSpec(uri=dataset, format="lance", episodes=episode_ids)
    return spec.model_copy(update={"source": source, "episodes": None})


def write_spec(spec: GenerationSpec, path: Path) -> Path:
    """Write ``spec`` as YAML to ``path`` (folders made); returns the path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(spec.model_dump(mode="json", exclude_defaults=True), sort_keys=False))
    return path


def recorded_episodes(uri: str) -> list[str]:
    """Ids of the recorded (not generated) episodes of the latest version of the dataset at ``uri``."""
    from storage.read import open_episodes

    t = open_episodes(uri).to_table(columns=["episode_id", "generated"])
    return sorted(
        str(i) for i, g in zip(t["episode_id"].to_pylist(), t["generated"].to_pylist(), strict=True) if not g
    )
