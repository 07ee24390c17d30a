"""Pure-JAX soft actor-critic: networks, tanh-Gaussian policy, Adam, losses, update, replay buffer."""

from mjxgrasp.agent.buffer import (
    ReplayBuffer,
    Transition,
    buffer_add,
    buffer_bytes,
    buffer_init,
    buffer_sample,
)
from mjxgrasp.agent.networks import (
    NetworkConfig,
    actor_apply,
    critic_apply,
    init_actor,
    init_critic,
)
from mjxgrasp.agent.optim import AdamState, adam_init, adam_update
from mjxgrasp.agent.sac import (
    LearnerState,
    SACConfig,
    learner_init,
    policy_action,
    sgd_step,
    update,
)

__all__ = [
    "AdamState",
    "LearnerState",
    "NetworkConfig",
    "ReplayBuffer",
    "SACConfig",
    "Transition",
    "actor_apply",
    "adam_init",
    "adam_update",
    "buffer_add",
    "buffer_bytes",
    "buffer_init",
    "buffer_sample",
    "critic_apply",
    "init_actor",
    "init_critic",
    "learner_init",
    "policy_action",
    "sgd_step",
    "update",
]
