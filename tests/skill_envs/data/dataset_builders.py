"""Write small files in each real dataset layout, with known values (linear ramps), for the loader tests."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from skill_envs.data.mime import LEFT_ARM_JOINTS, MIME_JOINT_KEYS, RIGHT_ARM_JOINTS


def mime_full_states(steps: int, left_rate: float, right_rate: float) -> np.ndarray:
    """(steps, 16) ramps: left joint j = left_rate * t + j, right joint j = right_rate * t + 10 + j,
    grippers = t / steps (left) and 1 - t / steps (right), both in [0, 1]."""
    t = np.arange(steps, dtype=np.float64)[:, None]
    left = left_rate * t + np.arange(7)
    right = right_rate * t + 10 + np.arange(7)
    grip = t[:, 0] / steps
    return np.column_stack([left, right, grip, 1.0 - grip])


def write_mime_demo(folder: Path, full: np.ndarray, extra_lines: dict[int, str] | None = None) -> Path:
    """Write joint_angles.txt (dict literals, keys in a shuffled order) and the two gripper files.

    ``extra_lines`` maps a position to a raw line inserted before the joint line with that index.
    """
    folder.mkdir(parents=True, exist_ok=True)
    names = LEFT_ARM_JOINTS + RIGHT_ARM_JOINTS
    others = sorted(MIME_JOINT_KEYS - set(names))
    lines = []
    for index, row in enumerate(full):
        if extra_lines and index in extra_lines:
            lines.append(extra_lines[index])
        entry = {name: 0.5 for name in others}
        # right arm first, so a loader that trusts positions instead of names gets the arms swapped
        entry.update({name: float(row[7 + j]) for j, name in enumerate(RIGHT_ARM_JOINTS)})
        entry.update({name: float(row[j]) for j, name in enumerate(LEFT_ARM_JOINTS)})
        lines.append(repr(entry))
    (folder / "joint_angles.txt").write_text("\n".join(lines) + "\n")
    (folder / "left_gripper.txt").write_text("\n".join(f"{v * 100:.6f}" for v in full[:, 14]) + "\n")
    (folder / "right_gripper.txt").write_text("\n".join(f"{v * 100:.6f}" for v in full[:, 15]) + "\n")
    return folder


def write_mime_processed(path: Path, entries: list) -> Path:
    """A ``MIMEDataArray_EEAugmented.npy``-like pickled object array of ``entries`` (dicts) at ``path``."""
    array = np.empty(len(entries), dtype=object)
    for i, entry in enumerate(entries):
        array[i] = entry
    np.save(path, array, allow_pickle=True)
    return path


def roboturk_states(steps: int, offset: float = 0.0) -> np.ndarray:
    """(steps, 12) raw Roboturk states: column c = 0.001 * c * t + c + offset; fingers 9, 10 open linearly."""
    t = np.arange(steps, dtype=np.float64)[:, None]
    states = 0.001 * np.arange(12) * t + np.arange(12) + offset
    states[:, 9] = -0.01 * t[:, 0]
    states[:, 10] = 0.01 * t[:, 0]
    return states


def write_roboturk_task(root: Path, task: str, demos: dict[int, np.ndarray]) -> Path:
    """Write ``<root>/<task>/demo.hdf5`` with ``data/demo_<k>/states`` for each k (numbered from 1)."""
    path = root / task / "demo.hdf5"
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as handle:
        data = handle.create_group("data")
        data.attrs["env"] = "SawyerPickPlace"
        for k, states in demos.items():
            group = data.create_group(f"demo_{k}")
            group.create_dataset("states", data=states)
            group.create_dataset("joint_velocities", data=np.zeros((len(states), 7)))
            group.create_dataset("gripper_actuations", data=np.zeros((len(states), 2)))
    return path


def truncate(path: Path, keep_fraction: float = 0.5) -> Path:
    """Cut a file to a fraction of its size, as an interrupted copy would."""
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep_fraction)])
    return path
