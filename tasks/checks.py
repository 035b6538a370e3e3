"""Fast checks of user input, run before Prefect starts so bad input fails in a second, writing nothing.

Each raises ``schemas.InputError`` (one line: file, field, message) or returns quietly. The tasks repeat
the full validation; these catch what is cheap to catch early.
"""

from __future__ import annotations

import math
from pathlib import Path

from schemas.errors import InputError
from schemas.placement import Placement, parse_points, read_grid
from tasks.optional import require


def check_session(session: Path, calibration: Path | None) -> str:
    """The session folder parses and has a calibration (its own or ``calibration``); returns its id."""
    from umigen.io.session_folder import read_session

    rec = read_session(session, calibration)
    if rec.calibration is None:
        raise InputError(
            session / rec.files.calibration,
            "<file>",
            "no calibration: give --calibration FILE (docs/session.md)",
        )
    return rec.manifest.session_id


def check_distinct(paths: list[Path], names: list[str], what: str) -> None:
    """No two inputs share a name (their episodes would share ids in one commit)."""
    for i, name in enumerate(names):
        if name in names[:i]:
            first = paths[names.index(name)]
            raise InputError(paths[i], what, f"{name} again (also {first}): give each only once")


def check_spec(spec_path: Path) -> str:
    """The spec parses and its source exists (a relative path is taken from the spec's folder);
    returns what names its episodes: its name, source and source episodes."""
    from storage.read import open_episodes
    from umigen.generation.job import read_spec
    from umigen.generation.sources import resolve_uri

    spec = read_spec(spec_path)
    uri = resolve_uri(spec.source.uri, spec_path)
    if spec.source.format == "dp3-zarr":
        if not Path(uri).exists():
            raise InputError(spec_path, "source.uri", f"{uri}: zarr not found")
        selected = spec.episodes
    else:
        try:
            open_episodes(uri)
        except FileNotFoundError as err:
            raise InputError(spec_path, "source.uri", f"no dataset ({err})") from None
        selected = spec.source.episodes
    return f"{spec.name} of {uri} {selected or 'all'}"


def check_template(spec_path: Path) -> None:
    """A spec template parses (its source is replaced, so it need not exist)."""
    from umigen.generation.job import read_spec

    read_spec(spec_path)


def check_calibration(path: Path | None) -> None:
    """A given calibration file parses."""
    if path is not None:
        from umigen.io.session_folder import read_calibration

        read_calibration(path)


def check_cron(cron: str) -> None:
    """A cron schedule that Prefect accepts ('' for none)."""
    if not cron:
        return
    from prefect.client.schemas.schedules import CronSchedule
    from pydantic import ValidationError

    try:
        CronSchedule(cron=cron)
    except ValidationError as err:
        raise InputError("<command line>", "--cron", InputError.from_validation("", err).message) from None


def check_dataset_uri(uri: str, field: str = "--out") -> None:
    """An output URI that names a local path (plain or ``file://``) must not be, or lie under, an
    existing regular file, nor be a new dataset whose name holds ``@``; an object-store URI must be
    reachable (a known scheme, an existing bucket)."""
    from storage.location import check_reachable

    if "://" in uri and not uri.startswith("file://"):
        check_reachable(uri, field)
        return
    path = Path(uri.removeprefix("file://"))
    for part in (path, *path.parents):
        if part.is_file():
            where = "is a file" if part == path else f"lies under the file {part}"
            raise InputError(uri, field, f"{where}, expected a dataset folder")
    if "@" in path.name and not path.exists():
        raise InputError(
            uri, field, f"'@' in a new dataset's name: {uri}@NAME would read version or tag NAME"
        )


def check_file_out(path: Path, field: str = "--out") -> None:
    """A file to write: its folder exists and it is not itself a folder."""
    if path.is_dir():
        raise InputError(path, field, "is a folder, expected a file to write")
    if not path.parent.is_dir():
        raise InputError(path, field, f"folder {path.parent} not found")


def check_tag_free(uri: str, tag: str | None) -> None:
    """A ``--tag`` must not already name a version other than the dataset's latest."""
    from storage.write import refuse_reserved_tag, tag_conflict

    refuse_reserved_tag(uri, tag, "--tag")
    if tag and (named := tag_conflict(uri, tag)) is not None:
        raise InputError(uri, "--tag", f"{tag!r} already names version {named}; choose another tag")


def check_sim_choices(tasks: list[str], robots: list[str], robot_flag: str = "--robots") -> None:
    """Every task and robot is one the simulation benchmark has."""
    for flag, names, known in (
        ("--task", tasks, require("umigen.sim.spec", "TASKS", "sim")),
        (robot_flag, robots, require("umigen.sim.spec", "ROBOTS", "sim")),
    ):
        for name in names:
            if name not in known:
                raise InputError("<command line>", flag, f"expected one of {', '.join(known)}, got {name!r}")


def check_placements(tasks: list[str], placements: str | None, radius_m: float) -> list[Placement]:
    """``--placements`` (a grid file, or ``x,y;x,y``) as placements of ``radius_m``, every point inside
    the one task's workspace; InputError naming the file (or flag) and field at fault."""
    if placements is None:
        return []
    if len(tasks) != 1:
        raise InputError(
            "<command line>", "--placements", f"placements are one task's; got {len(tasks)} tasks"
        )
    if not (radius_m >= 0 and math.isfinite(radius_m)):
        raise InputError("<command line>", "--placement-radius", f"expected metres >= 0, got {radius_m}")
    grid = Path(placements)
    from_file = grid.suffix.lower() in (".yaml", ".yml", ".json") or grid.is_file()
    if from_file and not grid.is_file():
        raise InputError(grid, "<file>", "placement grid file not found")
    points = read_grid(grid) if from_file else parse_points(placements)
    check_inside = require("umigen.sim.placement", "check_inside", "sim")
    try:
        check_inside(tasks[0], points)
    except ValueError as err:
        where, field = (grid, "points") if from_file else ("<command line>", "--placements")
        raise InputError(where, field, str(err)) from None
    return [Placement(xy=xy, radius_m=(radius_m, radius_m)) for xy in points]
