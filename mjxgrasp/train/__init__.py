"""Training: the generic pure-JAX SAC loop (``make_train``)."""

from mjxgrasp.train.loop import (
    TrainConfig,
    Trainer,
    TrainState,
    episode_table,
    make_train,
)

__all__ = ["TrainConfig", "TrainState", "Trainer", "episode_table", "make_train"]
