"""``umigen data lineage``: from a policy checkpoint or a dataset version back to what made it.

checkpoint → the dataset version it trained on → the commit's flow: ``generate`` → each spec (its
file's hash now, and whether it still hashes as when generated) → the source dataset version whose
episodes hash as the ones generated from → its ``collect`` commit → each session folder and its
calibration file (their hashes). Every step carries its hashes and version numbers; a file that has
gone since is named as missing, not skipped.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from schemas.errors import InputError
from storage import list_tags, list_versions
from storage.read import DatasetRef, open_episodes
from umigen.io.file_hash import file_sha256

TRAIN_CONFIG = Path("pretrained_model") / "train_config.json"


@dataclasses.dataclass
class Step:
    """One node of the lineage: what it is, its name, its facts and what it came from."""

    kind: str
    name: str
    facts: dict[str, object]
    parents: list[Step] = dataclasses.field(default_factory=list)

    def to_json(self) -> dict:
        return {
            "kind": self.kind,
            "name": self.name,
            **self.facts,
            "from": [p.to_json() for p in self.parents],
        }

    def lines(self, depth: int = 0) -> list[str]:
        facts = ", ".join(f"{k} {v}" for k, v in self.facts.items() if v not in (None, "", []))
        out = [
            f"{'  ' * depth}{'└ ' if depth else ''}{self.kind} {self.name}" + (f" ({facts})" if facts else "")
        ]
        for p in self.parents:
            out += p.lines(depth + 1)
        return out


def file_hash(path: Path) -> str | None:
    """SHA-256 of a file (hex), None if it is gone."""
    return file_sha256(path) if path.is_file() else None


def _checkpoint_dir(path: Path) -> Path:
    """A checkpoint folder (``…/checkpoints/000020``) or a training run's ``--out`` (its ``last``)."""
    if (path / TRAIN_CONFIG).is_file():
        return path
    last = path / "checkpoints" / "last"
    if last.is_file():
        return path / "checkpoints" / last.read_text().strip()
    raise InputError(path, TRAIN_CONFIG.as_posix(), "not a checkpoint folder (nor a training run's --out)")


def checkpoint_lineage(path: Path) -> Step:
    ckpt = _checkpoint_dir(path)
    config = json.loads((ckpt / TRAIN_CONFIG).read_text())
    ref = str(config["dataset"])
    if "dataset_version" in config:
        ref = f"{DatasetRef.parse(ref).uri}@{config['dataset_version']}"
    facts = {
        "policy": config.get("policy", {}).get("name") or config.get("policy", {}).get("kind"),
        "steps": config.get("steps"),
        "weights": file_hash(ckpt / "pretrained_model" / "model.safetensors"),
    }
    return Step("checkpoint", str(ckpt), facts, [dataset_lineage(ref)])


def _version_of(uri: str, version: int | str | None) -> int:
    if isinstance(version, str):
        tags = list_tags(uri)
        if version not in tags:
            raise InputError(uri, "version", f"no tag {version!r} (tags: {', '.join(tags) or 'none'})")
        return tags[version]
    versions = [v.version for v in list_versions(uri)]
    return versions[-1] if version is None else version


def dataset_lineage(ref: str) -> Step:
    """The lineage of one dataset version (``URI``, ``URI@N`` or ``URI@tag``)."""
    parsed = DatasetRef.parse(ref)
    version = _version_of(parsed.uri, parsed.version)
    info = next((v for v in list_versions(parsed.uri) if v.version == version), None)
    if info is None:
        raise InputError(parsed.uri, "version", f"no version {version}")
    lin = info.lineage
    eps = open_episodes(DatasetRef(parsed.uri, version)).to_table(columns=["episode_id", "content_hash"])
    flow = lin.get("flow", "?")
    step = Step(
        "dataset",
        f"{parsed.uri}@{version}",
        {
            "tags": ",".join(info.tags),
            "episodes": eps.num_rows,
            "flow": flow,
            "flow_run": lin.get("flow_run_id"),
            "code": lin.get("code_version"),
        },
    )
    if flow == "generate":
        step.parents = _generate_parents(lin)
    elif flow == "collect":
        step.parents = _collect_parents(lin)
    elif flow in ("import", "restore"):
        step.facts["from"] = lin.get("source") or f"version {lin.get('restored_version')}"
    return step


def _generate_parents(lin: dict[str, str]) -> list[Step]:
    from umigen.generation.job import read_spec, spec_hash
    from umigen.generation.sources import resolve_uri

    hashes = lin.get("spec_hash", "").split(",")
    sources = json.loads(lin.get("source_hashes", "{}"))
    out = []
    for i, path in enumerate(json.loads(lin.get("specs", "[]"))):
        spec_file = Path(path)
        facts: dict[str, object] = {
            "spec_hash": hashes[i] if i < len(hashes) else None,
            "file": file_hash(spec_file),
        }
        step = Step("spec", path, facts)
        if spec_file.is_file():
            spec = read_spec(spec_file)
            facts["now"] = "unchanged" if spec_hash(spec) == facts["spec_hash"] else "edited since"
            if spec.source.format == "lance":
                uri = resolve_uri(spec.source.uri, spec_file)
                step.parents = [_source_version(uri, sources)]
            else:
                zarr = resolve_uri(spec.source.uri, spec_file)
                step.parents = [Step("zarr", zarr, {"exists": Path(zarr).exists()})]
        else:
            facts["now"] = "missing"
        out.append(step)
    return out


def _source_version(uri: str, source_hashes: dict[str, str]) -> Step:
    """The newest version of ``uri`` whose episodes hash as the generated episodes' sources did."""
    for info in reversed(list_versions(uri)):
        t = open_episodes(DatasetRef(uri, info.version)).to_table(columns=["episode_id", "content_hash"])
        stored = dict(zip(t["episode_id"].to_pylist(), t["content_hash"].to_pylist(), strict=True))
        if source_hashes and all(stored.get(e) == h for e, h in source_hashes.items()):
            step = dataset_lineage(f"{uri}@{info.version}")
            step.facts["sources"] = ", ".join(f"{e} {h[:12]}" for e, h in source_hashes.items())
            return step
    return Step("dataset", uri, {"sources": "no version holds the episodes generated from (changed since)"})


def _collect_parents(lin: dict[str, str]) -> list[Step]:
    calibrations = json.loads(lin.get("calibrations", "{}"))
    out = []
    for session in json.loads(lin.get("sessions", "[]")):
        folder = Path(session)
        step = Step("session", session, {"session.json": file_hash(folder / "session.json")})
        cal = calibrations.get(session)
        if cal:
            now = file_hash(Path(cal["path"]))
            state = "unchanged" if now == cal["sha256"] else ("missing" if now is None else f"now {now}")
            step.parents = [Step("calibration", cal["path"], {"sha256": cal["sha256"], "file": state})]
        out.append(step)
    return out


def lineage(target: str) -> Step:
    """A checkpoint folder's lineage, or a dataset version's (``URI@v``)."""
    path = Path(target)
    if path.is_dir() and not (path / "frames.lance").exists():
        return checkpoint_lineage(path)
    return dataset_lineage(target)
