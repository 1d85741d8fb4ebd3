"""Checkpoints of a stable-baselines3 SAC run that load without running code from the file.

SB3's ``SAC.save`` pickles part of the model and ``save_replay_buffer`` pickles the whole buffer; loading
either unpickles, which this project does not do with files it finds on disk. :func:`save_sac` writes one
``torch.save`` file of tensors, numbers and strings only, read back with ``torch.load(weights_only=True)``:

- the policy's state dict (actor, critics, target critics; a ``PriorKLPolicy``'s frozen prior and feature
  scaling are in it too) and the optimisers' states, the entropy coefficient (tuned or fixed) and its optimiser;
- the replay buffer's filled rows (``ReplayBuffer``, ``DictReplayBuffer`` or ``HerReplayBuffer``: episode
  starts and lengths, and the stored ``infos`` that ``copy_info_dict=True`` keeps, each info key as one stacked
  array over the rows that have it);
- ``VecNormalize``'s running statistics when the model trains under one;
- the counters (``num_timesteps``, updates, episodes) and a JSON-able ``state`` of the caller's own (progress,
  curve, the settings it must match).

:func:`load_sac` restores all of it into a model built with the same settings and env. The random streams are not
in the file: a resumed run reseeds (:func:`load_sac` leaves that to the caller) and starts a fresh episode, so its
numbers differ from an unbroken run's, as a resumed PPO run's do (``agents.hrl.train_hrl``).
"""

from __future__ import annotations

import json
import os
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from skill_envs.common import atomic_path

FORMAT = "skill_envs.sac_checkpoint/2"  # 2: VecNormalize statistics by name in one dict
_SEP = "/"


class CheckpointError(ValueError):
    """A checkpoint file that cannot be read back, or that belongs to another model."""


# ------------------------------------------------------------------------------------------ infos
def _flatten(info: dict, prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in info.items():
        if _SEP in str(key):
            raise CheckpointError(f"info key {key!r} contains {_SEP!r}; a checkpoint cannot store it")
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat |= _flatten(value, name + _SEP)
        else:
            flat[name] = value
    return flat


def _kind(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "bool"
    if isinstance(value, (int, np.integer)):
        return "int"
    if isinstance(value, (float, np.floating)):
        return "float"
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return "array"
    raise CheckpointError(f"info value {value!r} ({type(value).__name__}) is not a number or numeric array; "
                          "a checkpoint stores only those")


def pack_infos(infos: list[dict]) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """``infos`` (one dict per buffer row, nested dicts of numbers and numeric arrays) as ``(kinds, tensors)``:
    per flattened key ``k`` (nested keys joined by ``/``), ``tensors[k + ":rows"]`` the rows that have it and
    ``tensors[k]`` their values: numbers stacked, arrays raveled and concatenated with their shapes in
    ``tensors[k + ":shapes"]`` (they may differ in length). ``CheckpointError`` when a key's values change kind,
    number of dimensions or dtype."""
    columns: dict[str, list] = {}
    rows: dict[str, list[int]] = {}
    kinds: dict[str, str] = {}
    for row, info in enumerate(infos):
        for key, value in _flatten(info).items():
            kind = _kind(value)
            if kinds.setdefault(key, kind) != kind:
                raise CheckpointError(f"info key {key!r} holds a {kind} in row {row} and a {kinds[key]} before it; "
                                      "a checkpoint stores one kind per key")
            columns.setdefault(key, []).append(value)
            rows.setdefault(key, []).append(row)
    tensors: dict[str, torch.Tensor] = {}
    for key, values in columns.items():
        tensors[key + ":rows"] = torch.as_tensor(rows[key], dtype=torch.int64)
        if kinds[key] != "array":
            tensors[key] = torch.as_tensor(np.array(values))
            continue
        arrays = [np.asarray(v) for v in values]  # ragged: a skill env's last step runs fewer low-level steps
        if len({(a.ndim, a.dtype) for a in arrays}) > 1:
            raise CheckpointError(f"info key {key!r} changes its number of dimensions or dtype between rows; a "
                                  "checkpoint cannot store it")
        tensors[key] = torch.from_numpy(np.concatenate([a.ravel() for a in arrays]))
        tensors[key + ":shapes"] = torch.as_tensor(np.array([a.shape for a in arrays], dtype=np.int64))
    return kinds, tensors


def unpack_infos(kinds: dict[str, str], tensors: dict[str, torch.Tensor], n: int) -> list[dict]:
    """The ``n`` info dicts :func:`pack_infos` packed (numbers as Python numbers, arrays as numpy arrays)."""
    infos: list[dict] = [{} for _ in range(n)]
    cast = {"bool": bool, "int": int, "float": float}
    for key, kind in kinds.items():
        rows = tensors[key + ":rows"].numpy()
        if kind == "array":
            shapes = tensors[key + ":shapes"].numpy().reshape(len(rows), -1)
            ends = np.cumsum([int(np.prod(shape)) for shape in shapes])
            flat = tensors[key].numpy()
            values = [flat[end - int(np.prod(shape)):end].reshape(shape) for end, shape in zip(ends, shapes)]
        else:
            values = tensors[key].numpy()
        *parents, leaf = key.split(_SEP)
        for row, value in zip(rows, values):
            target = infos[int(row)]
            for parent in parents:
                target = target.setdefault(parent, {})
            target[leaf] = value.copy() if kind == "array" else cast[kind](value)
    return infos


# ------------------------------------------------------------------------------------------ buffer
def _buffer_arrays(buffer) -> list[tuple[str, np.ndarray]]:
    """``(name, array)`` of every per-row array of an SB3 replay buffer (Dict observations one per key)."""
    pairs: list[tuple[str, np.ndarray]] = []
    for name in ("observations", "next_observations"):
        stored = getattr(buffer, name, None)
        if isinstance(stored, dict):
            pairs += [(f"{name}{_SEP}{key}", array) for key, array in stored.items()]
        elif stored is not None:
            pairs.append((name, stored))
    return pairs + [(name, getattr(buffer, name)) for name in ("actions", "rewards", "dones", "timeouts", "ep_start",
                                                               "ep_length") if hasattr(buffer, name)]


def _buffer_tensors(buffer) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    n = int(buffer.buffer_size if buffer.full else buffer.pos)
    tensors = {name: torch.from_numpy(np.ascontiguousarray(array[:n])) for name, array in _buffer_arrays(buffer)}
    meta: dict[str, Any] = {"class": type(buffer).__name__, "buffer_size": int(buffer.buffer_size),
                            "n_envs": int(buffer.n_envs), "pos": int(buffer.pos), "full": bool(buffer.full),
                            "rows": n}
    if hasattr(buffer, "_current_ep_start"):
        tensors["current_ep_start"] = torch.from_numpy(np.array(buffer._current_ep_start))
    infos = getattr(buffer, "infos", None)
    if infos is not None and getattr(buffer, "copy_info_dict", False):
        flat = [infos[row, env] for row in range(n) for env in range(buffer.n_envs)]
        kinds, packed = pack_infos([dict(i) if i is not None else {} for i in flat])
        meta["info_kinds"] = kinds
        tensors |= {f"infos{_SEP}{k}": v for k, v in packed.items()}
    return meta, tensors


def _restore_buffer(buffer, meta: dict[str, Any], tensors: dict[str, torch.Tensor], path: Path) -> None:
    ours = {"class": type(buffer).__name__, "buffer_size": int(buffer.buffer_size), "n_envs": int(buffer.n_envs)}
    theirs = {k: meta[k] for k in ours}
    if ours != theirs:
        raise CheckpointError(f"{path} holds a replay buffer {theirs}, the model's is {ours}; delete the checkpoint "
                              "to start afresh")
    n = int(meta["rows"])
    pairs = _buffer_arrays(buffer)
    for name, array in pairs:  # every check before the first write
        value = tensors.get(name)
        if value is None or tuple(value.shape) != (n, *array.shape[1:]):
            raise CheckpointError(f"{path}: buffer array {name} is {None if value is None else tuple(value.shape)}, "
                                  f"the model's rows are {array.shape[1:]}; delete the checkpoint to start afresh")
    for name, array in pairs:
        array[:n] = tensors[name].numpy()
    if hasattr(buffer, "_current_ep_start"):
        buffer._current_ep_start = tensors["current_ep_start"].numpy().copy()
    if "info_kinds" in meta:
        prefix = f"infos{_SEP}"
        packed = {k[len(prefix):]: v for k, v in tensors.items() if k.startswith(prefix)}
        flat = unpack_infos(meta["info_kinds"], packed, n * buffer.n_envs)
        for i, info in enumerate(flat):
            buffer.infos[i // buffer.n_envs, i % buffer.n_envs] = info
    buffer.pos, buffer.full = int(meta["pos"]), bool(meta["full"])


# ------------------------------------------------------------------------------------------ model
def _running_stats(vec) -> dict[str, Any]:
    """``VecNormalize``'s ``RunningMeanStd`` objects by name: one per observation key (``obs:<key>``, or ``obs:``
    for a flat observation) and ``ret``."""
    obs = vec.obs_rms if isinstance(vec.obs_rms, dict) else {"": vec.obs_rms}
    return {f"obs:{key}": rms for key, rms in obs.items()} | {"ret": vec.ret_rms}


def save_sac(model, path: str | os.PathLike, state: dict[str, Any] | None = None) -> Path:
    """Writes ``model`` (an SB3 ``SAC`` or subclass) and its replay buffer to ``path`` atomically (a temp file
    renamed over it), with the JSON-able ``state`` of the caller; returns the path."""
    path = Path(path)
    buffer_meta, buffer = _buffer_tensors(model.replay_buffer)
    meta: dict[str, Any] = {
        "format": FORMAT, "algorithm": type(model).__name__, "state": state or {},
        "counters": {"num_timesteps": int(model.num_timesteps), "n_updates": int(model._n_updates),
                     "episode_num": int(model._episode_num)},
        "buffer": buffer_meta,
    }
    data: dict[str, Any] = {
        "policy": model.policy.state_dict(),
        "actor_optimizer": model.actor.optimizer.state_dict(),
        "critic_optimizer": model.critic.optimizer.state_dict(),
        "buffer": buffer,
    }
    if model.ent_coef_optimizer is not None:
        data["log_ent_coef"] = model.log_ent_coef.detach().clone()
        data["ent_coef_optimizer"] = model.ent_coef_optimizer.state_dict()
    else:
        data["ent_coef_tensor"] = model.ent_coef_tensor.detach().clone()
    vec = model.get_vec_normalize_env()
    if vec is not None:
        data["vec_normalize"] = {name: {"mean": torch.as_tensor(r.mean), "var": torch.as_tensor(r.var),
                                        "count": float(r.count)} for name, r in _running_stats(vec).items()}
    data["meta"] = json.dumps(meta)
    with atomic_path(path) as tmp:
        torch.save(data, tmp)
    return path


def read_checkpoint(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(meta, data)`` of a :func:`save_sac` file, read with ``weights_only=True``; ``FileNotFoundError`` when it
    is missing, :class:`CheckpointError` naming the fix when it is unreadable or not such a file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no SAC checkpoint at {path}")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
        meta = json.loads(data["meta"])
    except (OSError, RuntimeError, EOFError, KeyError, TypeError, ValueError, zipfile.BadZipFile,
            pickle.UnpicklingError) as exc:
        first = (str(exc).splitlines() or [""])[0][:200]
        why = ("it holds objects other than tensors, numbers and strings, or is damaged"
               if isinstance(exc, pickle.UnpicklingError) else f"{type(exc).__name__}: {first}")
        raise CheckpointError(f"{path} is not a readable SAC checkpoint ({why}); delete it to start the run "
                              "afresh") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a SAC checkpoint of format {FORMAT!r}; delete it to start the run "
                              "afresh")
    return meta, data


def load_sac(model, path: str | os.PathLike, checkpoint: tuple[dict[str, Any], dict[str, Any]] | None = None
             ) -> dict[str, Any]:
    """Restores a :func:`save_sac` file into ``model`` (built with the same algorithm, policy, spaces and buffer
    as the saved one) and returns the caller's ``state``. ``checkpoint``: what :func:`read_checkpoint` returned for
    ``path``, if the caller has read it already. :class:`CheckpointError` names the fix when the file is
    unreadable or was written by another kind of model; ``model`` is then unchanged."""
    path = Path(path)
    meta, data = read_checkpoint(path) if checkpoint is None else checkpoint
    if meta["algorithm"] != type(model).__name__:
        raise CheckpointError(f"{path} holds a {meta['algorithm']}, the model is a {type(model).__name__}; delete "
                              "the checkpoint to start afresh")
    ours = model.policy.state_dict()
    theirs = data["policy"]
    shapes = {k: tuple(v.shape) for k, v in ours.items()}
    if shapes != {k: tuple(v.shape) for k, v in theirs.items()}:
        raise CheckpointError(f"{path} holds a policy of other layers or sizes than the model's; delete the "
                              "checkpoint to start afresh")
    tuned = model.ent_coef_optimizer is not None
    if tuned != ("log_ent_coef" in data):
        raise CheckpointError(f"{path} was saved with a {'tuned' if not tuned else 'fixed'} entropy coefficient, the "
                              "model's is the other; delete the checkpoint to start afresh")
    vec = model.get_vec_normalize_env()
    if (vec is not None) != ("vec_normalize" in data):
        raise CheckpointError(f"{path} was saved {'without' if vec is not None else 'with'} VecNormalize, the model "
                              "trains the other way; delete the checkpoint to start afresh")
    _restore_buffer(model.replay_buffer, meta["buffer"], data["buffer"], path)
    model.policy.load_state_dict(theirs)
    model.actor.optimizer.load_state_dict(data["actor_optimizer"])
    model.critic.optimizer.load_state_dict(data["critic_optimizer"])
    if tuned:
        with torch.no_grad():
            model.log_ent_coef.copy_(data["log_ent_coef"])
        model.ent_coef_optimizer.load_state_dict(data["ent_coef_optimizer"])
    else:
        model.ent_coef_tensor = data["ent_coef_tensor"].to(model.device)
    if vec is not None:
        for name, r in _running_stats(vec).items():
            stats = data["vec_normalize"][name]
            r.mean, r.var, r.count = stats["mean"].numpy().copy(), stats["var"].numpy().copy(), stats["count"]
    counters = meta["counters"]
    model.num_timesteps, model._n_updates = int(counters["num_timesteps"]), int(counters["n_updates"])
    model._episode_num = int(counters["episode_num"])
    return meta["state"]


__all__ = ["FORMAT", "CheckpointError", "load_sac", "pack_infos", "read_checkpoint", "save_sac", "unpack_infos"]
