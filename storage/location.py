"""Where a dataset's two Lance tables live, for local folders and object-store URIs alike.

Object-store credentials and endpoints come from the environment (``AWS_ACCESS_KEY_ID``,
``AWS_SECRET_ACCESS_KEY``, ``AWS_REGION``, ``AWS_ENDPOINT_URL`` for an S3-compatible server).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from schemas.errors import InputError

FRAMES = "frames.lance"
EPISODES = "episodes.lance"


def is_remote(uri: str) -> bool:
    return "://" in uri and not uri.startswith("file://")


def absolute(uri: str) -> str:
    """A local dataset path made absolute (a flow or deployment may run from another folder); an
    object-store URI as given."""
    return uri if "://" in uri else str(Path(uri).resolve())


def check_reachable(uri: str, field: str = "--out") -> None:
    """InputError unless the object store of ``uri`` can be reached: a scheme Lance knows, a bucket
    that exists (a local path passes). Asked before any work, so that a run does not find out only
    when it commits."""
    if not is_remote(uri):
        return
    from storage.lance_api import open_table  # imports Lance: only when an object store is named

    try:
        open_table(table_uri(uri, FRAMES))
    except (ValueError, OSError) as err:
        text = str(err)
        if "was not found" in text:
            return  # the store answers: no dataset there yet
        code = re.search(r"<Code>(\w+)</Code>", text)
        reason = code.group(1) if code else text.splitlines()[0]
        raise InputError(uri, field, f"cannot reach the object store: {reason}") from None


def table_uri(uri: str, table: str) -> str:
    """``<uri>/<table>`` without doubling slashes."""
    return f"{uri.rstrip('/')}/{table}"


def storage_options(uri: str) -> dict[str, str] | None:
    """Lance storage options for an object-store URI, from the environment; None for local paths."""
    if not is_remote(uri):
        return None
    opts: dict[str, str] = {}
    for env, key in (
        ("AWS_ACCESS_KEY_ID", "aws_access_key_id"),
        ("AWS_SECRET_ACCESS_KEY", "aws_secret_access_key"),
        ("AWS_REGION", "region"),
        ("AWS_ENDPOINT_URL", "endpoint"),
    ):
        if os.environ.get(env):
            opts[key] = os.environ[env]
    endpoint = opts.get("endpoint", "")
    if endpoint.startswith("http://"):
        opts["allow_http"] = "true"
    if endpoint:
        opts["virtual_hosted_style_request"] = "false"
    return opts
