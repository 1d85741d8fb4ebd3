"""A cell's ``results.json``: its provenance (cell, config, skill models, translator, command, machine) and
each method's result under the fingerprint it was computed with, saved (atomically) as each one finishes."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from agents.hrl import HRLConfig
from benchmarks.experiments.transfer.config import CellConfig
from benchmarks.experiments.transfer.inputs import CellInputs
from skill_envs.common import atomic_write_json


def _jsonable(obj: Any) -> Any:
    """``obj`` as it reads back from JSON (tuples become lists), so stored and fresh values compare equal."""
    return json.loads(json.dumps(obj))


class CellResults:
    """The content of one cell's ``results.json``, read back on a rerun and written after every change."""

    def __init__(self, path: Path, config: CellConfig, inputs: CellInputs, hrl_config: HRLConfig,
                 command: str = "", machine: dict | None = None):
        self.path = path
        """The ``results.json`` file."""
        self.data: dict[str, Any] = json.loads(path.read_text()) if path.is_file() else {}
        """What is (to be) stored; its ``methods`` entries survive reruns."""
        c = config
        self.data.update({
            "cell": {"pair": c.pair, "source": c.source, "target": c.target, "task": c.task, "seed": c.seed,
                     "translator": inputs.translator_label, "translator_spec": c.translator},
            "config": {**asdict(c), "methods": list(c.methods)},
            "hrl_config": hrl_config.to_dict(),
            **inputs.provenance(),
            "eval_seeds": c.eval_seeds,
            "command": command,
            "machine": machine or {},
        })
        self.data.setdefault("methods", {})

    @property
    def methods(self) -> dict[str, dict]:
        """Method name -> its stored result (with its ``fingerprint``)."""
        return self.data["methods"]

    def save(self) -> None:
        atomic_write_json(self.path, self.data)

    def done(self, method: str, fingerprint: dict) -> dict | None:
        """The stored result of ``method`` if it was computed with ``fingerprint``, else None."""
        stored = self.methods.get(method)
        if stored is not None and stored.get("fingerprint") == _jsonable(fingerprint):
            return stored
        return None

    def record(self, method: str, fingerprint: dict, result: dict) -> dict:
        """Stores (and saves) ``result`` of ``method`` under ``fingerprint``; returns it as stored."""
        self.methods[method] = _jsonable({"fingerprint": fingerprint, **result})
        self.save()
        return self.methods[method]

    def set(self, key: str, value: Any) -> None:
        """Sets a top-level entry (a figure's path, the episodes-to-reach summary) and saves."""
        self.data[key] = value
        self.save()
