"""Time UMIGen on DemoGen's flower job in-process, imports excluded, as ``time_demogen.py`` times
DemoGen: ``time_umigen.py loop|e2e`` prints ``umigen_<mode>_s SECONDS``.

The job is the same: flower's 3 source demos × 16 placements (DemoGen's own), 1024 points, DemoGen's
stepwise replanning, VAO off. The clock covers what DemoGen's covers: reading the source zarr and
labelling it, generating every demo, and (``e2e``) writing them, here into a new Lance dataset.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import umigen.io.dp3_zarr  # noqa: F401  (imports excluded: the reader imports zarr lazily)
from schemas.generation import GenerationSpec
from storage import materialise
from tests.generation.demogen_reference import DATA, demogen_spec
from umigen.generation import load_job

TASK, REPLAN = "flower", "stepwise"


def run(mode: str, spec: GenerationSpec, out: str) -> None:
    """Generate ``spec``'s job (and with ``e2e`` write it to ``out``)."""
    job = load_job(DATA / f"{TASK}_spec.json", spec)
    episodes = [e for i in range(len(job.sources)) for e in job.generate(i)]
    if mode == "e2e":
        materialise(out, episodes, tag="bench")


def main() -> None:
    mode = sys.argv[1] if len(sys.argv) > 1 else "e2e"
    if mode not in ("loop", "e2e"):
        raise SystemExit(f"usage: time_umigen.py loop|e2e (got {mode!r})")
    spec = demogen_spec(TASK, REPLAN)  # made before the clock starts, as DemoGen's config is
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run(mode, spec, str(Path(d) / "generated"))
        print(f"umigen_{mode}_s {time.perf_counter() - t0:.3f}")


if __name__ == "__main__":
    main()
