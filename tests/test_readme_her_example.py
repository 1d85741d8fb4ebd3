"""The README's SAC + HER skill-env example runs as written (with fewer timesteps)."""

from __future__ import annotations

import re
from pathlib import Path

import torch

README = Path(__file__).resolve().parents[1] / "README.md"
TITLE = "### Training with SB3: SAC + HER on a skill env\n"


def test_sac_her_skill_env_example_trains():
    body = README.read_text(encoding="utf-8").split(TITLE, 1)[1].split("\n#", 1)[0]
    (block,) = re.findall(r"```python\n(.*?)```", body, flags=re.DOTALL)
    assert "copy_info_dict=True" in block
    # Fewer timesteps, and a small buffer instead of SB3's default million transitions (hundreds of MB).
    short = block.replace("total_timesteps=20_000", "total_timesteps=105").replace(
        'SAC("MultiInputPolicy", env,', 'SAC("MultiInputPolicy", env, buffer_size=2_000,')
    assert short.count("105") == 1 and short.count("buffer_size=2_000") == 1
    namespace: dict = {}
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # SAC's small batches gain nothing from threads on a shared machine
    try:
        exec(compile(short, "README.md#training-with-sb3", "exec"), namespace)
    finally:
        torch.set_num_threads(threads)
    model = namespace["model"]
    assert model.num_timesteps == 105 and model.replay_buffer.copy_info_dict
    assert model._n_updates > 0  # it trained on HER-relabelled batches (learning_starts is SAC's default 100)
