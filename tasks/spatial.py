"""The spatial experiment's own steps (``flows.spatial``): its config checked against the task's region,
the placements of each stage, the generation specs of its sources, each generated dataset's observation
fidelity (a cached task), and the report (JSON, markdown, heatmap PNG) written whole.
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from prefect import task
from pydantic import ValidationError

from schemas.episode import Episode
from schemas.errors import InputError
from schemas.placement import Placement
from schemas.spatial import POLICIES, Counts, Fidelity, SpatialConfig, SpatialReport
from storage.read import read_episodes
from tasks.caching import cached
from tasks.optional import require
from umigen.io.atomic import write_atomic

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments" / "spatial"
"""The committed configs, ``<task>.yaml`` each."""
TRAINED_ON = "Panda"
POLICY_NAMES = {
    "vao_on": "VAO on",
    "vao_off": "VAO off",
    "source_only": "sources only",
    "oracle": "oracle (expert demos)",
}


def config_path(task_name: str, given: Path | None) -> Path:
    return given if given is not None else EXPERIMENTS / f"{task_name}.yaml"


def read_config(path: Path, task_name: str | None = None) -> SpatialConfig:
    """The experiment config at ``path``, its sources and points inside the task's region; InputError
    naming the file and field at fault (also when it is another task's than ``task_name``)."""
    if not path.is_file():
        raise InputError(path, "<file>", "experiment config not found")
    try:
        config = SpatialConfig.model_validate(yaml.safe_load(path.read_text()))
    except yaml.YAMLError as err:
        raise InputError(path, "<file>", f"not YAML: {' '.join(str(err).split())}") from None
    except ValidationError as err:
        raise InputError.from_validation(path, err) from None
    if task_name is not None and config.task != task_name:
        raise InputError(path, "task", f"the config is {config.task}'s, the command asks for {task_name}")
    check_inside = require("umigen.sim.placement", "check_inside", "sim")
    for field in ("sources", "points"):
        try:
            check_inside(config.task, getattr(config, field))
        except ValueError as err:
            raise InputError(path, field, str(err)) from None
    return config


def point_placements(config: SpatialConfig) -> list[Placement]:
    """The evaluated points, each trial within ``evaluation.radius_m``."""
    r = config.evaluation.radius_m
    return [Placement(xy=xy, radius_m=(r, r)) for xy in config.points]


def region_placement(task_name: str) -> Placement:
    """Trials at random over the whole region."""
    return require("umigen.sim.placement", "whole_region", "sim")(task_name)


def region_of(task_name: str) -> Any:
    return require("umigen.sim.placement", "region_of", "sim")(task_name)


def exact(xy: list[tuple[float, float]]) -> list[Placement]:
    return [Placement(xy=p) for p in xy]


def oracle_xy(config: SpatialConfig) -> list[tuple[float, float]]:
    """Where the oracle's expert demos are: every generated placement, once per source."""
    return [xy for _ in config.sources for xy in config.generated_xy()]


def write_specs(
    sources: list[Episode], dataset: str, config: SpatialConfig, vao: str, folder: Path
) -> list[Path]:
    """One generation spec per source episode (``umigen.sim.generation_specs``): the task's placed object
    at each evaluated point (absolute), the 3 × 3 grid around it, VAO ``vao`` (on | off); written to
    ``folder`` only when changed, so a re-run leaves the files (and the generation's cache) alone."""
    generation_spec = require("umigen.sim.generation_specs", "generation_spec", "sim")
    placed = region_of(config.task).object
    placements = [{placed: {"at": list(xy)}} for xy in config.points]
    perturbations = config.perturbation.model_dump()
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for src in sources:
        spec = generation_spec(src, dataset, placements, vao) | {"perturbations": perturbations}
        path = folder / f"{src.meta.episode_id}.yaml"
        text = yaml.safe_dump(spec, sort_keys=False)
        if not path.is_file() or path.read_text() != text:
            write_atomic(path, text)
        paths.append(path)
    return paths


@task(name="replay-fidelity", task_run_name="replay-fidelity-{dataset}", **cached())
def dataset_fidelity(dataset: str, sources: str, episodes: int, seed: int = 0) -> Fidelity:
    """``episodes`` of the generated dataset version ``dataset`` (chosen with ``seed``) replayed in the
    simulator, in this process, against their sources in ``sources`` (``umigen.sim.replay``)."""
    from storage.read import list_episode_ids

    replay_all = require("umigen.sim.replay", "replay_all", "sim")
    ids = list_episode_ids(dataset)
    chosen = sorted(np.random.default_rng(seed).choice(ids, min(episodes, len(ids)), replace=False).tolist())
    generated = read_episodes(dataset, chosen)
    by_id = {s.meta.episode_id: s for s in read_episodes(sources)}
    results = replay_all(generated, by_id)
    nn = [r.nn_distance_m for r in results]
    unseen = [r.unseen_share for r in results]
    return Fidelity(
        episodes=len(results),
        nn_mm=1000 * float(np.nanmean(np.concatenate(nn))) if nn else float("nan"),
        unseen_share=float(np.nanmean(np.concatenate(unseen))) if unseen else float("nan"),
        replay_successes=sum(r.success for r in results),
    )


def counts(cell: Any) -> Counts:
    return Counts(successes=cell.successes, trials=cell.trials)


def commit() -> str:
    out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False)
    return out.stdout.strip() or "unknown"


def _rate(c: Counts | None) -> str:
    return "–" if c is None else f"{100 * c.rate:.0f}% ({c.successes}/{c.trials})"


def _mean(report: SpatialReport, policy: str) -> str:
    found = [getattr(p, policy) for p in report.points if getattr(p, policy) is not None]
    if not found:
        return "–"
    return f"{100 * sum(c.successes for c in found) / sum(c.trials for c in found):.1f}%"


def to_markdown(report: SpatialReport, heatmap: str) -> str:
    c = report.config
    head = "| point (x, y) m | " + " | ".join(POLICY_NAMES[p] for p in POLICIES) + " |"
    rule = "|---|" + "---|" * len(POLICIES)
    rows = [
        f"| ({p.xy[0]:.3f}, {p.xy[1]:.3f}) | " + " | ".join(_rate(getattr(p, k)) for k in POLICIES) + " |"
        for p in report.points
    ]
    rows.append("| **mean over the points** | " + " | ".join(_mean(report, k) for k in POLICIES) + " |")
    rows.append(
        "| random over the region | " + " | ".join(_rate(getattr(report.random, k)) for k in POLICIES) + " |"
    )
    arms = list(report.arms)
    arm_rows = [
        "| point (x, y) m | Panda | " + " | ".join(arms) + " |",
        "|---|---|" + "---|" * len(arms),
    ] + [
        f"| ({p.xy[0]:.3f}, {p.xy[1]:.3f}) | {_rate(p.vao_on)} | "
        + " | ".join(_rate(report.arms[a].points[i]) for a in arms)
        + " |"
        for i, p in enumerate(report.points)
    ]
    data = [
        "| dataset | version | episodes | replayed | nn (mm) | unseen | replay successes |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, d in report.datasets.items():
        f = d.fidelity
        fid = "| – | – | – | – |"
        if f is not None:
            fid = f"| {f.episodes} | {f.nn_mm:.2f} | {100 * f.unseen_share:.1f}% "
            fid += f"| {f.replay_successes}/{f.episodes} |"
        data.append(f"| {name} | `{d.dataset}` | {d.episodes} {fid}")
    trained = [
        f"| training {name} (over resumed runs) | {m:.1f} |" for name, m in report.train_minutes.items()
    ]
    times = ["| stage (this run; cached stages take seconds) | minutes |", "|---|---|", *trained] + [
        f"| {t.stage} | {t.minutes:.1f} |" for t in report.wall_minutes
    ]
    region = report.region
    return "\n".join(
        [
            f"# Spatial generalisation on {report.task}: VAO on vs off",
            "",
            f"Written by `umigen experiment spatial --task {report.task}` (`flows/spatial.py`) at commit "
            f"{report.commit} on {report.machine}, finished {report.finished}. The JSON beside this file "
            "holds the same counts.",
            "",
            f"The {report.placed_object} is placed anywhere in x ∈ [{region['xy_min'][0]:g}, "
            f"{region['xy_max'][0]:g}], y ∈ [{region['xy_min'][1]:g}, {region['xy_max'][1]:g}] m "
            "(base frame); "
            f"{len(c.sources)} scripted-expert Panda source demos at "
            + ", ".join(f"({x:g}, {y:g})" for x, y in c.sources)
            + f"; {len(c.points)} evaluated points. Generated: sources × points × "
            f"{c.perturbation.count} (the 3 × 3 grid of "
            f"±{c.perturbation.spacing_m:g} m around each point, the {report.placed_object} only, "
            "`rest: static`, wrist camera), once with VAO and once without. Policies: W-DP3 (preset "
            f"`{c.train.preset}`, {c.train.steps} steps, batch {c.train.batch_size}, seed {c.train.seed}) on "
            "each dataset, on the sources alone, and on as many scripted-expert demos as generated at the "
            f"same placements (oracle). Each point: {c.evaluation.trials} trials, the object uniformly "
            f"within ±{c.evaluation.radius_m:g} m of it; random: {c.evaluation.random_trials} trials "
            f"anywhere in the region; trial i resets with seed {c.seed} + i for every policy.",
            "",
            f"![success per evaluated point]({heatmap})",
            "",
            "## Success per evaluated point (Panda)",
            "",
            head,
            rule,
            *rows,
            "",
            "## The VAO-on policy, trained on the Panda, on other arms",
            "",
            *(arm_rows if arms else ["Not evaluated."]),
            "",
            "## Datasets and their observation fidelity",
            "",
            "Replayed generated episodes (`umigen.sim.replay`): `nn` the mean symmetric nearest-neighbour "
            "distance between each generated wrist cloud and the one the simulator renders at the same "
            "frame; `unseen` the share of generated points the camera could not see.",
            "",
            *data,
            "",
            "## Wall times",
            "",
            *times,
            "",
            "## Commands",
            "",
            *[f"    {cmd}" for cmd in report.commands],
            "",
        ]
    )


def write_report(report: SpatialReport, out_dir: Path) -> list[Path]:
    """``spatial_<task>.json``, ``.md`` and ``.png`` (the heatmap) in ``out_dir``, each written whole."""
    spatial_heatmap = require("umigen.viz.heatmap", "spatial_heatmap", "viz")
    stem = out_dir / f"spatial_{report.task}"
    png, js, md = stem.with_suffix(".png"), stem.with_suffix(".json"), stem.with_suffix(".md")
    region = report.region
    panels = {POLICY_NAMES[k]: [(p.xy, getattr(p, k)) for p in report.points] for k in POLICIES}
    image = spatial_heatmap(
        {
            name: [(xy, None if c is None else (c.successes, c.trials)) for xy, c in cells]
            for name, cells in panels.items()
        },
        (region["xy_min"], region["xy_max"]),
        report.sources,
        f"{report.task}: success per evaluated point",
    )
    import io

    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    write_atomic(png, buffer.getvalue())
    write_atomic(js, report.model_dump_json(indent=2) + "\n")
    write_atomic(md, to_markdown(report, png.name))
    return [js, md, png]
