"""Demonstration data: the :class:`Trajectory` every loader returns, our robomimic-layout corpus
(writer and reader), and loaders for the real MIME (Baxter) and Roboturk (Sawyer) files.

Every loader returns a :class:`LoadResult` whose :class:`LoadSummary` counts what was skipped and why;
bad input raises :class:`DatasetError` naming the file (and line or demo).
"""

from skill_envs.data.mime import load_mime_processed, load_mime_raw
from skill_envs.data.robomimic import (
    CorpusDemo,
    CorpusInfo,
    CorpusWriter,
    corpus_info,
    existing_demo_count,
    read_corpus,
    write_corpus,
)
from skill_envs.data.roboturk import load_roboturk
from skill_envs.data.trajectory import (
    DatasetError,
    LoadResult,
    LoadSummary,
    Trajectory,
    downsample,
    state_differences,
)

__all__ = [
    "CorpusDemo",
    "CorpusInfo",
    "CorpusWriter",
    "DatasetError",
    "LoadResult",
    "LoadSummary",
    "Trajectory",
    "corpus_info",
    "downsample",
    "existing_demo_count",
    "load_mime_processed",
    "load_mime_raw",
    "load_roboturk",
    "read_corpus",
    "state_differences",
    "write_corpus",
]
