"""``umigen data query`` (Lance SQL filters) and ``umigen data lineage`` (back to sessions and
calibration files)."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from flows.cli import app
from tasks.lineage import file_hash


def run(*args: str) -> str:
    r = CliRunner().invoke(app, list(args))
    assert r.exit_code == 0, r.output
    return r.stdout


def test_query_filters_episodes_with_sql(small):
    rows = json.loads(
        run("data", "query", small.generated, "--where", "generated AND placement_id = 1", "--json")
    )
    assert [r["episode_id"] for r in rows] == [small.generated_ids[1]]
    assert rows[0]["source_episode_id"] == small.source_id and rows[0]["vao"] is True
    where = f"source_episode_id = '{small.source_id}'"
    rows = json.loads(
        run("data", "query", small.generated, "--where", where, "--columns", "episode_id,length", "--json")
    )
    assert [set(r) for r in rows] == [{"episode_id", "length"}] * len(small.generated_ids)


def test_query_prints_a_table_and_reads_frames(small):
    out = run(
        "data",
        "query",
        f"{small.generated}@kiwi",
        "--frames",
        "--where",
        "frame = 0",
        "--columns",
        "episode_id,frame",
    )
    lines = out.strip().splitlines()
    assert lines[0] == "episode_id\tframe" and sorted(lines[1:]) == sorted(
        f"{e}\t0" for e in small.generated_ids
    )


def test_bad_queries_are_one_line(small):
    r = CliRunner().invoke(app, ["data", "query", small.generated, "--where", "nope = 3"])
    assert r.exit_code == 2 and "--where: 'nope = 3':" in r.output and "No field named nope" in r.output
    r = CliRunner().invoke(app, ["data", "query", small.generated, "--columns", "episode_id,colour"])
    assert r.exit_code == 2 and "--columns: no column 'colour'" in r.output


def test_lineage_walks_from_a_generated_version_to_the_session_and_its_calibration(small):
    tree = json.loads(run("data", "lineage", f"{small.generated}@kiwi", "--json"))
    assert tree["kind"] == "dataset" and tree["name"] == f"{small.generated}@1" and tree["flow"] == "generate"
    (spec,) = tree["from"]
    assert spec["kind"] == "spec" and spec["name"] == str(small.spec) and spec["now"] == "unchanged"
    assert spec["file"] == file_hash(small.spec)
    (source,) = spec["from"]
    assert (
        source["name"] == f"{small.recorded}@1"
        and source["flow"] == "collect"
        and small.source_id in source["sources"]
    )
    (session,) = source["from"]
    assert session["kind"] == "session" and session["session.json"] is not None
    (calibration,) = session["from"]
    assert calibration["kind"] == "calibration" and calibration["file"] == "unchanged"
    text = run("data", "lineage", small.generated)
    assert text.splitlines()[0].startswith(f"dataset {small.generated}@1") and "└ calibration" in text
