"""The learners of skill_envs: TVI skill learning (:mod:`agents.tvi`), translator training
(:mod:`agents.translators`), hierarchical RL on the skill-latent envs (:mod:`agents.hrl`) and zero-shot
transfer through a translator (:mod:`agents.transfer`)."""
