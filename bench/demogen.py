"""DemoGen's own generator, the peer the generation benches run beside ours in the same run.

The generator is TEA-Lab/DemoGen's, unmodified (MIT), in ``../shared/reference/demogen`` with the
script that makes its virtual environment (``scripts/setup.sh`` builds it as ``.venv-demogen``); it is
run, never copied. Its job is flower: 3 source demos × 16 placements = 48 demos, 4,976 frames, video
off, DemoGen's stepwise replanning (its flower config).

- ``in_process_s("loop" | "e2e")``: its ``time_demogen.py`` in a new process, which times the
  generator in-process with imports excluded (``loop``: its zarr + hdf5 writer replaced by a no-op);
- ``gen_demo_s()``: wall time of its own command, ``gen_demo.py --config-name=flower``, from a fresh
  shell, writing its zarr + hdf5 into a fresh data root (copied there before the clock starts).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT.parent / "shared" / "reference" / "demogen"
SOURCE = ROOT.parent / "shared" / "data" / "demogen" / "source"
PYTHON = ROOT / ".venv-demogen" / "bin" / "python"
TASK = "flower"


def require() -> None:
    """Raise ``SystemExit`` naming what is missing when DemoGen cannot be run here."""
    if not (REFERENCE / "time_demogen.py").is_file() or not SOURCE.is_dir():
        raise SystemExit(f"DemoGen's reference is not here: {REFERENCE} and {SOURCE} are needed")
    if not PYTHON.is_file():
        raise SystemExit(
            f"DemoGen's environment is missing: bash {REFERENCE / 'setup.sh'} {PYTHON.parents[1]}"
        )


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr[-3000:]}")
    return r.stdout


def timed_s(python: Path, script: Path, tool: str, mode: str) -> float:
    """The seconds a timing script prints as ``{tool}_{mode}_s S``, run by ``python`` in a fresh
    temporary folder."""
    with tempfile.TemporaryDirectory() as cwd:
        out = _run([str(python), str(script), mode], Path(cwd))
    line = next(ln for ln in out.splitlines() if ln.startswith(f"{tool}_{mode}_s"))
    return float(line.split()[1])


def in_process_s(mode: str) -> float:
    """Seconds DemoGen's generator takes on flower in-process, imports excluded (``time_demogen.py``)."""
    return timed_s(PYTHON, REFERENCE / "time_demogen.py", "demogen", mode)


def gen_demo_s() -> float:
    """Wall seconds of ``gen_demo.py --config-name=flower`` from a fresh shell (video off)."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        shutil.copytree(SOURCE, work / "datasets" / "source")
        shutil.copytree(REFERENCE / "data" / "sam_mask", work / "sam_mask")
        cmd = [
            str(PYTHON),
            str(REFERENCE / "demo_generation" / "gen_demo.py"),
            f"--config-name={TASK}",
            f"data_root={work}",
            "generation.render_video=False",
            f"hydra.run.dir={work / 'hydra'}",
        ]
        # its package layout as DemoGen's install makes it: the policies' package importable
        env = os.environ | {"PYTHONPATH": str(REFERENCE / "diffusion_policies")}
        t0 = time.perf_counter()
        _run(cmd, work, env)
        wall = time.perf_counter() - t0
        if not any((work / "datasets" / "generated").glob("*.zarr")):
            raise RuntimeError(f"{' '.join(cmd)} wrote no dataset")
        return wall
