"""Lance datasets of episodes: materialise (merge-insert, one tagged commit), read, versions, lineage.

A dataset URI (a local folder or an object-store prefix such as ``s3://bucket/prefix``) holds
``frames.lance`` (one row per frame) and ``episodes.lance`` (one row per episode); DESIGN.md §6.
"""

from storage.read import DatasetRef, list_episode_ids, open_frames, read_episode, read_episodes
from storage.versions import VersionInfo, diff_versions, list_tags, list_versions, restore_version
from storage.write import MaterialiseResult, materialise

__all__ = [
    "DatasetRef",
    "MaterialiseResult",
    "VersionInfo",
    "diff_versions",
    "list_episode_ids",
    "list_tags",
    "list_versions",
    "materialise",
    "open_frames",
    "read_episode",
    "read_episodes",
    "restore_version",
]
