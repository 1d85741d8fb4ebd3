"""Native vector environments: N sub-environments stepped together in one process.

Reached by ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` for every registered
id (the ids register these classes as their ``vector_entry_point``)::

    envs = gym.make_vec("SkillEnvs/Push-Sawyer-v0", num_envs=8, vectorization_mode="vector_entry_point")
    obs, infos = envs.reset(seed=0)          # sub-env i is seeded with 0 + i, as SyncVectorEnv does
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())

Design:

* The N sub-environments are the single-env classes themselves (unwrapped): resets, rendering and
  attribute access run exactly the code a ``gym.make`` env runs, and steps keep the sub-envs' own state.
  They share ONE compiled ``MjModel`` (``skill_envs.scene.build_model`` caches it per robot and boxes; the
  model is never mutated) and each has its own ``MjData``.
* One vector step runs each sub-env's step in three phases: the action check and servo commands of all
  sub-envs as array operations in the calling thread; their ``mj_step`` calls on a small thread pool (one
  thread per usable CPU, at most N, the calling thread included; ``mj_step`` releases the GIL, so the
  threads simulate in parallel and never wait for Python); then the observations, rewards and infos of all
  of them as array operations again (:mod:`skill_envs.envs.vector.batched`, bit for bit the single env's
  code path, which a sub-env whose physics fails takes itself). The vector infos of such steps are built
  as arrays, without a dict per sub-env.
* Skill-latent ids (:class:`SkillVectorEnv`): each low-level step of a skill calls the frozen low-level
  policy ONCE for all stepping sub-envs (``SkillModel.act`` on ``(B, 8)`` states, ``(B, 16)`` skills),
  then steps their low-level envs as one batched low-level step; the rest is :meth:`SkillEnv.step`'s
  logic line for line.
* Gymnasium's vector conventions: a ``Dict`` of stacked observations, ``float64`` rewards, ``bool``
  terminations / truncations, infos as a dict of arrays each with a ``_key`` mask (as
  :meth:`gymnasium.vector.VectorEnv._add_info` builds them). The time limit of the registered id
  (``max_episode_steps``) is applied per sub-env as ``TimeLimit`` does.
* Autoreset: ``metadata["autoreset_mode"]`` is ``AutoresetMode.NEXT_STEP`` by default (Gymnasium's
  default: the step after an episode ends resets that sub-env, returning its reset observation, reward 0
  and its reset info); ``autoreset_mode="same_step"`` (final observation and info in
  ``infos["final_obs"]`` / ``infos["final_info"]``) and ``"disabled"`` are accepted as by
  :class:`gymnasium.vector.SyncVectorEnv`.
* Results are bit-identical to ``gym.vector.SyncVectorEnv([lambda: gym.make(id)] * N)`` given the same
  seeds and actions (``tests/skill_envs/test_vector_envs.py``). Two documented differences: an info entry
  whose arrays differ in shape between sub-envs (a skill step's ``achieved_goals`` when sub-envs ran different numbers of
  low-level steps, e.g. after a physics error or a partial ``reset_mask`` reset) becomes an object array
  instead of the ``ValueError`` ``SyncVectorEnv`` raises; and an exception inside a sub-env's step (a bad
  action is refused up front, before any sub-env steps) leaves the other sub-envs stepped: reset then.
"""

from skill_envs.envs.vector.base import NativeVectorEnv
from skill_envs.envs.vector.low_level import ManipulationVectorEnv
from skill_envs.envs.vector.pool import usable_cpus
from skill_envs.envs.vector.skill import SkillVectorEnv

__all__ = ["ManipulationVectorEnv", "NativeVectorEnv", "SkillVectorEnv", "usable_cpus"]
