"""The README's SAC + HER skill-env example runs as written (with fewer timesteps)."""

from __future__ import annotations

import re
from pathlib import Path

import torch

README = Path(__file__).resolve().parents[1] / "README.md"
TITLE = "### Training with SB3: SAC + HER on a skill env\n"


def readme_block(title: str) -> str:
    """The one ```python block under the README heading ``title``."""
    body = README.read_text(encoding="utf-8").split(title, 1)[1].split("\n#", 1)[0]
    (block,) = re.findall(r"```python\n(.*?)```", body, flags=re.DOTALL)
    return block


def run_block(code: str, name: str) -> dict:
    """Runs ``code`` with one torch thread (SAC's small batches gain nothing from threads on a shared machine);
    returns its namespace."""
    namespace: dict = {}
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        exec(compile(code, f"README.md#{name}", "exec"), namespace)
    finally:
        torch.set_num_threads(threads)
    return namespace


def test_sac_her_skill_env_example_trains():
    block = readme_block(TITLE)
    assert "copy_info_dict=True" in block
    # Fewer timesteps, and a small buffer instead of SB3's default million transitions (hundreds of MB).
    short = block.replace("total_timesteps=20_000", "total_timesteps=105").replace(
        'SAC("MultiInputPolicy", env,', 'SAC("MultiInputPolicy", env, buffer_size=2_000,')
    assert short.count("105") == 1 and short.count("buffer_size=2_000") == 1
    namespace = run_block(short, "training-with-sb3")
    model = namespace["model"]
    assert model.num_timesteps == 105 and model.replay_buffer.copy_info_dict
    assert model._n_updates > 0  # it trained on HER-relabelled batches (learning_starts is SAC's default 100)


EFFECT_TITLE = "### Reach in 500 episodes: SAC + HER in the effect space\n"


def test_effect_space_recipe_trains_on_scaled_observations_and_evaluates():
    block = readme_block(EFFECT_TITLE)
    short = (block.replace("total_timesteps=2_000", "total_timesteps=12")
             .replace("range(1_000_000, 1_000_100)", "range(1_000_000, 1_000_002)")
             .replace('SAC("MultiInputPolicy", venv,',
                      'SAC("MultiInputPolicy", venv, buffer_size=2_000, learning_starts=8,'))
    for part in ("total_timesteps=12", "1_000_002", "learning_starts=8"):
        assert short.count(part) == 1, part
    namespace = run_block(short, "reach-in-500-episodes")
    model, venv = namespace["model"], namespace["venv"]
    assert model.num_timesteps == 12 and model._n_updates == 4 * 4 and model.gamma == 0.9
    assert venv.obs_rms["observation"].count > 12 and len(namespace["successes"]) == 2
    assert model.observation_space["observation"].shape == (13,)  # the task part only


DEMO_TITLE = "### Starting from the expert's skills: SAC with a KL to a cloned prior\n"


def test_demo_sac_example_clones_and_trains():
    block = readme_block(DEMO_TITLE)
    short = (block.replace("range(2_000_000, 2_000_400)", "range(2_000_000, 2_000_003)")
             .replace("total_timesteps=2_000", "total_timesteps=12")
             .replace("actor_delay=100 *", "actor_delay=1 *")
             .replace("fit_prior(model, expert)", "fit_prior(model, expert, steps=50)")
             .replace("DemoSAC(PriorKLPolicy, env,", "DemoSAC(PriorKLPolicy, env, buffer_size=2_000,"))
    for part in ("2_000_003", "total_timesteps=12", "actor_delay=1 *", "steps=50", "buffer_size=2_000"):
        assert short.count(part) == 1, part
    namespace = run_block(short, "starting-from-the-experts-skills")
    model, expert = namespace["model"], namespace["expert"]
    assert len(expert) == 3 * 4 and expert.successes.all()  # Reach: 4 skill steps an episode
    assert model.num_timesteps == 12 and bool(model.actor.prior_active) and model.target_entropy == -1.0
