"""Annotate (load and check a generation job) and generate one branch of its fan-out.

``annotate`` parses the spec, loads its source episodes and their annotations and returns a small
``JobPlan``; ``plan.branches()`` splits the fan-out into one ``Branch`` per source episode × placement,
a placement's perturbations generated together. Each Prefect task run has a cost of its own
(``docs/performance.md``, ``bench/fanout.py``), so placements with few perturbations are grouped
(consecutive placements, at least ``min_episodes`` episodes per task; with the Kiwi protocol's 9
perturbations a branch is exactly one placement). A branch's cache key covers only
what its episodes depend on: the spec less the other placements and sources, its own placements, and
its source episode's content; so editing one placement recomputes that placement's branches alone, and
adding a source episode computes only the new source's branches. A worker
loads the job itself (once per process) from the spec, so only the small plan travels to Dask workers;
it checks the sources still hash the same.
"""

from __future__ import annotations

import threading
from pathlib import Path

from prefect import task
from pydantic import BaseModel, ConfigDict

from schemas.annotation import Annotation
from schemas.episode import Episode
from schemas.generation import GenerationSpec
from storage import read_episodes
from storage.write import content_hash, stored_hashes
from tasks.caching import cached, code_digest, fingerprint
from tasks.logs import generated_line, say, timed
from umigen import generation
from umigen.generation import GenerationJob
from umigen.generation.job import read_spec, spec_hash, variant_hash, write_annotations
from umigen.generation.sources import resolve_uri


class Branch(BaseModel):
    """One generate task: source episode ``source_index`` of a job × placements ``placement_ids``."""

    model_config = ConfigDict(frozen=True)

    spec_path: str
    spec: GenerationSpec
    source_index: int
    n_sources: int
    source_id: str
    source_hash: str
    annotation: Annotation
    placement_ids: list[int]
    episodes: int

    @property
    def name(self) -> str:
        first, last = self.placement_ids[0], self.placement_ids[-1]
        return f"{self.source_id}-p{first}" + (f"-{last}" if last != first else "")

    def cache_fingerprint(self) -> str:
        """What this branch's episodes depend on: the spec less its path, its source list and the other
        placements and sources' boxes; this source's content, boxes and annotation (from the spec, a
        saved file or automatic); its placements. So adding a source episode to the spec, or editing
        another placement, leaves this branch's key alone."""
        variants = [
            variant_hash(self.spec, self.n_sources, self.source_index, p, self.annotation)
            for p in self.placement_ids
        ]
        return fingerprint(self.placement_ids, variants, self.source_hash)


class JobPlan(BaseModel):
    """A checked generation job: its spec, source episodes (ids, content hashes), annotations."""

    model_config = ConfigDict(frozen=True)

    spec_path: str
    spec: GenerationSpec
    spec_hash: str
    source_ids: list[str]
    source_hashes: list[str]
    annotations: list[Annotation]
    perturbations: int

    @property
    def num_episodes(self) -> int:
        return len(self.source_ids) * len(self.spec.placements) * self.perturbations

    def branches(self, min_episodes: int = 1) -> list[Branch]:
        """One branch per source × group of consecutive placements of ``>= min_episodes`` episodes."""
        n = len(self.spec.placements)
        size = min(n, max(1, -(-min_episodes // self.perturbations)))
        groups = [list(range(p, min(p + size, n))) for p in range(0, n, size)]
        return [
            Branch(
                spec_path=self.spec_path,
                spec=self.spec,
                source_index=i,
                n_sources=len(self.source_ids),
                source_id=sid,
                source_hash=self.source_hashes[i],
                annotation=self.annotations[i],
                placement_ids=group,
                episodes=len(group) * self.perturbations,
            )
            for i, sid in enumerate(self.source_ids)
            for group in groups
        ]


def load_job(spec_path: Path | str, spec: GenerationSpec | None = None) -> GenerationJob:
    """``umigen.generation.load_job``, reading Lance sources with storage."""
    return generation.load_job(spec_path, spec, read_episodes)


def inputs_fingerprint(spec_path: Path) -> str:
    """A cheap content hash of what ``spec_path``'s job reads besides the spec's text: its source (the
    zarr's files, or the stored content hashes of the Lance episodes it selects), resolved as
    generation resolves it, its saved annotation file, and where the spec is (the plan records it,
    and lineage names it). ``annotate`` loads and checks them for real."""
    spec = read_spec(spec_path)
    where = str(Path(spec_path).resolve())
    uri = resolve_uri(spec.source.uri, spec_path)
    annotations = spec.annotation.file if spec.annotation is not None else None
    saved = Path(resolve_uri(annotations, spec_path)) if annotations else None
    if spec.source.format == "dp3-zarr":
        return fingerprint(where, Path(uri), saved)
    hashes = stored_hashes(uri)
    wanted = spec.source.episodes if spec.source.episodes is not None else sorted(hashes)
    return fingerprint(where, [(eid, hashes.get(eid)) for eid in wanted], saved)


def warm_up(spec_paths: list[Path]) -> None:
    """Do the first-use work of ``annotate`` ahead (imports, code digest), e.g. while the API starts."""
    code_digest(__name__)
    if any(read_spec(p).source.format == "dp3-zarr" for p in spec_paths):
        import umigen.io.dp3_zarr  # noqa: F401  (zarr is slow to import)


_jobs: dict[tuple[str, str], tuple[GenerationJob, list[str]]] = {}
"""(spec path, spec hash) → the loaded job and its sources' content hashes, once per process."""
_jobs_lock = threading.Lock()


def _remember(job: GenerationJob) -> list[str]:
    """Keep ``job`` for the branches run in this process; returns its sources' content hashes."""
    hashes = [content_hash(s.episode) for s in job.sources]
    with _jobs_lock:
        _jobs[(str(job.spec_path), job.spec_hash)] = (job, hashes)
    return hashes


def _fits(branch: Branch, job: GenerationJob, hashes: list[str]) -> bool:
    i = branch.source_index
    return hashes[i] == branch.source_hash and job.annotations[i] == branch.annotation


def job_of(branch: Branch) -> GenerationJob:
    """The branch's job, loaded (and its sources hashed) once per process, its source and annotation
    checked against the plan's: a job kept from an older plan (its source or annotation file edited
    since) is loaded again."""
    key = (branch.spec_path, spec_hash(branch.spec))
    with _jobs_lock:
        known = _jobs.get(key)
    if known is None or not _fits(branch, *known):
        _remember(load_job(branch.spec_path, branch.spec))
        with _jobs_lock:
            known = _jobs[key]
    if not _fits(branch, *known):
        raise RuntimeError(
            f"{branch.spec_path}: source: episode {branch.source_id} or its annotation changed since it "
            "was annotated"
        )
    return known[0]


@task(name="annotate", task_run_name="annotate-{spec_path.stem}", **cached())
def annotate(spec_path: Path, inputs: str) -> JobPlan:
    """Load and check the job of ``spec_path`` (``inputs``: its ``inputs_fingerprint``, for the key)."""
    job = load_job(spec_path)
    hashes = _remember(job)
    spec = job.spec
    say(
        f"annotate {spec.name}: {len(job.sources)} source episode(s) × {len(spec.placements)} placements × "
        f"{spec.perturbations.count} perturbation(s) = {job.num_episodes} episodes to generate"
    )
    return JobPlan(
        spec_path=str(spec_path),
        spec=job.spec,
        spec_hash=job.spec_hash,
        source_ids=[s.episode.meta.episode_id for s in job.sources],
        source_hashes=hashes,
        annotations=job.annotations,
        perturbations=job.spec.perturbations.count,
    )


def save_annotations(path: Path, plan: JobPlan) -> Path:
    """Write ``plan``'s annotations to ``path`` as the editable ``AnnotationSet`` JSON, atomically."""
    return write_annotations(path, plan.annotations)


@task(
    name="generate",
    task_run_name="generate-{branch.name}",
    **cached(),
)
def generate_branch(branch: Branch) -> list[Episode]:
    """The generated episodes of one source episode × its placements (all their perturbations)."""
    job = job_of(branch)
    variants = [v for v in job.variants if v.placement_id in branch.placement_ids]
    with timed() as clock:
        episodes = job.generate(branch.source_index, variants)
    spec = branch.spec
    say(generated_line(branch.name, episodes, spec.points, spec.vao.enabled, clock["s"]))
    return episodes
