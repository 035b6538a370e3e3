"""Where a dataset's two Lance tables live, for local folders and object-store URIs alike.

Object-store credentials and endpoints come from the environment (``AWS_ACCESS_KEY_ID``,
``AWS_SECRET_ACCESS_KEY``, ``AWS_REGION``, ``AWS_ENDPOINT_URL`` for an S3-compatible server).
"""

from __future__ import annotations

import os
from pathlib import Path

FRAMES = "frames.lance"
EPISODES = "episodes.lance"


def is_remote(uri: str) -> bool:
    return "://" in uri and not uri.startswith("file://")


def absolute(uri: str) -> str:
    """A local dataset path made absolute (a flow or deployment may run from another folder); an
    object-store URI as given."""
    return uri if "://" in uri else str(Path(uri).resolve())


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
