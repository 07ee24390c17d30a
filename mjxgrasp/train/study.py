"""The study driver behind train.py: every framework x every seed in one process, resumable.

Each framework is one vmapped group (its own observation size and reward): the models of a group
are seeds of one pure `train(key)` (mjxgrasp.train.loop.make_train) vmapped over keys, and one
jitted function advances every group by `chunk_iters` iterations. Between chunks the driver writes
per-model episode logs (CSV, mjxgrasp.train.logs), per-framework TensorBoard scalars and, every
`checkpoint_every` chunks (and on Ctrl-C), an atomic checkpoint of the whole training state, so
`--resume` continues to the same result as an uninterrupted run. The settings are a StudyConfig
(mjxgrasp.train.config).
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.env.grasp_env import GraspRefineEnv
from mjxgrasp.physics.mujoco_log import mujoco_log_to
from mjxgrasp.train.checkpoint import CheckpointError, load_checkpoint, load_meta, save_checkpoint
from mjxgrasp.train.config import (
    CONFIG_VERSION,
    ConfigVersionError,
    StudyConfig,
    metrics_added_since,
    saved_version,
)
from mjxgrasp.train.logs import EpisodeLogs, ScalarBoard
from mjxgrasp.train.loop import make_train

CHECKPOINT = "checkpoint.npz"


@dataclasses.dataclass
class Group:
    """One framework's vmapped models."""

    framework: str
    env: GraspRefineEnv
    trainer: Any
    seeds: np.ndarray


class EngineCache:
    """Each configuration's built groups (envs and trainers) and the programs compiled from them.

    Building a configuration's envs and compiling its training chunk takes a minute or more on
    a CPU. Drivers given the same cache share both for configurations of one fingerprint (which
    leaves out only the chunking, and the compiled chunks are keyed by their length and
    devices). train.py runs one driver per process and needs none shared; the tests share one
    across their many runs of a tiny configuration (tests/test_study.py), so it compiles once.
    Entries are kept for the cache's lifetime."""

    def __init__(self) -> None:
        self._engines: dict[str, tuple[list[Group], dict[Any, Any]]] = {}

    def get(
        self, config: StudyConfig, build: Callable[[], list[Group]]
    ) -> tuple[list[Group], dict[Any, Any]]:
        """(groups, compiled programs by key) of `config`, the groups built by `build()` the
        first time."""
        key = config.fingerprint()
        if key not in self._engines:
            self._engines[key] = (build(), {})
        return self._engines[key]


class Study:
    """Builds the groups, runs chunks, writes logs and checkpoints (see module docstring)."""

    def __init__(
        self,
        config: StudyConfig,
        out: str,
        devices: Sequence[Any] | None = None,
        engines: EngineCache | None = None,
    ):
        """`devices`: where the models train, default every device JAX sees (on a CPU, one
        per core when train.py sets them up: mjxgrasp.devices). `engines`: a cache shared with
        other drivers of the same configuration (a resume in the same process, the tests), so
        they reuse its envs and compiled chunks instead of compiling again; default a fresh
        one of this driver's own."""
        self.config = config
        self.out = out
        self.devices = list(devices) if devices is not None else jax.devices()
        train_config = config.train_config()
        self.num_iters = train_config.num_iters
        self.steps_per_iter = train_config.steps_per_iter

        def build() -> list[Group]:
            seeds = np.arange(config.first_seed, config.first_seed + config.seeds)
            groups = []
            for framework in config.frameworks:
                env = GraspRefineEnv(config.env_config(framework))
                groups.append(Group(framework, env, make_train(env, train_config), seeds))
            return groups

        engines = engines if engines is not None else EngineCache()
        self.groups, self._compiled = engines.get(config, build)
        self.logs = EpisodeLogs(
            out,
            [(g.framework, g.seeds) for g in self.groups],
            self.steps_per_iter,
            config.envs_per_model,
        )

    # state ------------------------------------------------------------------------------------
    def init_states(self) -> tuple:
        """Fresh training states: the same seed keys in every framework (paired comparisons)."""
        if "init" not in self._compiled:
            self._compiled["init"] = jax.jit(
                lambda keys: tuple(jax.vmap(g.trainer.init)(keys) for g in self.groups)
            )
        keys = jax.vmap(jax.random.key)(jnp.asarray(self.groups[0].seeds, jnp.uint32))
        return self.place(self._compiled["init"](keys))

    def mesh(self) -> jax.sharding.Mesh | None:
        """The model axis split over the devices; None on one device, or when the device count
        does not divide the seeds (every framework's group then runs on the first device)."""
        if len(self.devices) < 2 or self.config.seeds % len(self.devices):
            return None
        return jax.sharding.Mesh(np.array(self.devices), ("models",))

    def place(self, states: tuple) -> tuple:
        """Shard the model axis (every leaf's leading axis) over the mesh, or put it all on the
        first device.

        Multi-host: call `jax.distributed.initialize()` first; `jax.devices()` then spans every
        host and the same mesh shards the models across them.
        """
        mesh = self.mesh()
        if mesh is None:
            where = self.devices[0]
        else:
            where = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("models"))
        return jax.tree_util.tree_map(lambda x: jax.device_put(x, where), states)

    def chunk_fn(self, n_iters: int):
        """`n_iters` training iterations of every model: states -> (states, logs), jitted.

        On a mesh the chunk runs as a `shard_map`: each device trains its own slice of the
        models, env steps (and the MuJoCo C calls, one per device) included. Models never
        interact, so the result equals one device's to float rounding (tests/test_devices.py).
        """
        mesh = self.mesh()
        key = (n_iters, None if mesh is None else tuple(d.id for d in self.devices))
        if key not in self._compiled:

            def run(states):
                outs = [
                    jax.vmap(lambda s, g=g: g.trainer.run_chunk(s, n_iters))(state)
                    for g, state in zip(self.groups, states, strict=True)
                ]
                return tuple(o[0] for o in outs), tuple(o[1] for o in outs)

            if mesh is not None:
                models = jax.sharding.PartitionSpec("models")
                run = jax.shard_map(
                    run, mesh=mesh, in_specs=models, out_specs=models, check_vma=False
                )
            # not donated: on Ctrl-C the last completed state must still be there to save
            self._compiled[key] = jax.jit(run)
        return self._compiled[key]

    # files ------------------------------------------------------------------------------------
    def checkpoint_path(self) -> str:
        return os.path.join(self.out, CHECKPOINT)

    def write_config(self) -> None:
        os.makedirs(self.out, exist_ok=True)
        with open(os.path.join(self.out, "config.json"), "w") as handle:
            json.dump(
                {"config": self.config.to_dict(), "fingerprint": self.config.fingerprint()},
                handle,
                indent=2,
            )

    def save(self, states: tuple, iterations_done: int) -> None:
        meta = {
            "iterations_done": iterations_done,
            "fingerprint": self.config.fingerprint(),
            "frameworks": list(self.config.frameworks),
            "seeds": self.config.seeds,
            "config_version": CONFIG_VERSION,
        }
        save_checkpoint(
            self.checkpoint_path(),
            {g.framework: s for g, s in zip(self.groups, states, strict=True)},
            meta,
        )

    def restore(self) -> tuple[tuple, int]:
        path = self.checkpoint_path()
        meta = load_meta(path)
        try:
            version = saved_version(meta)
        except ConfigVersionError as error:
            raise CheckpointError(f"checkpoint {path}: {error}") from error
        if meta.get("fingerprint") != self.config.fingerprint():
            raise CheckpointError(
                f"checkpoint {path} was written by another configuration "
                f"(fingerprint {meta.get('fingerprint')} vs {self.config.fingerprint()}); "
                "resume with the run's own settings (see its config.json)"
            )
        template = {g.framework: s for g, s in zip(self.groups, self.init_states(), strict=True)}
        tree, meta = load_checkpoint(path, template, state_added_since(version))
        done = int(meta["iterations_done"])
        self.logs.truncate(done * self.steps_per_iter * self.config.envs_per_model)
        return self.place(tuple(tree[g.framework] for g in self.groups)), done


def state_added_since(version: int) -> Callable[[str], bool] | None:
    """The checkpoint leaves of training state added after `version` (the env metrics of
    `config.metrics_added_since`), which a checkpoint of that version lacks and a resume takes
    from the fresh state; None where there are none (every leaf must be there)."""
    metrics = metrics_added_since(version)
    if not metrics:
        return None
    endings = tuple(
        ending for name in metrics for ending in (f".metrics[{name!r}]", f"['metrics'][{name!r}]")
    )
    return lambda leaf_name: leaf_name.endswith(endings)


class StopRequested(KeyboardInterrupt):
    """The driver stopped at a chunk's end on SIGTERM or Ctrl-C, after saving a checkpoint (a
    KeyboardInterrupt, so callers that handle Ctrl-C handle it too)."""


class StopRequests:
    """SIGTERM and Ctrl-C (SIGINT) recorded as a request to stop, answered by the driver at the
    end of the chunk that is running.

    The handlers only record the signal: an exception raised from a signal handler lands
    wherever the main thread happens to be, and where that is a gc callback (jax registers one)
    Python prints it and drops it, so the run went on with the signal lost. A second Ctrl-C
    raises KeyboardInterrupt at once (the last checkpoint stays: saves are atomic); a second
    SIGTERM is recorded like the first, so a scheduler's repeated stop does not cut the save
    short. A SIGINT that is ignored when the block starts (a background job under nohup) stays
    ignored. Main thread only; elsewhere nothing is installed and `requested` stays None."""

    def __init__(self) -> None:
        self.requested: str | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        name = signal.Signals(signum).name
        if self.requested is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt(f"{name} again")
        if self.requested is None:
            self.requested = name
            again = " (Ctrl-C again stops at once)" if signum == signal.SIGINT else ""
            print(
                f"\n{name}: stopping after the running chunk, with a checkpoint{again}",
                file=sys.stderr,
                flush=True,
            )

    def __enter__(self) -> StopRequests:
        if threading.current_thread() is threading.main_thread():
            wanted = [signal.SIGTERM]
            if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
                wanted.append(signal.SIGINT)
            for signum in wanted:
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous.clear()


def run_study(
    config: StudyConfig,
    out: str,
    resume: bool = False,
    progress: bool = True,
    engines: EngineCache | None = None,
) -> dict:
    """Train every model of `config`, writing into `out`. Returns a small summary dict.

    The logs always agree with the checkpoint: a resume drops the rows written after it, and a
    run that died before its first checkpoint (its config.json and logs but no checkpoint)
    starts again from the beginning, with or without --resume, without its old rows. `engines`:
    as for `Study`."""
    study = Study(config, out, engines=engines)
    has_checkpoint = os.path.isfile(study.checkpoint_path())
    if resume and not has_checkpoint and os.path.isfile(os.path.join(out, "config.json")):
        print(f"{out} has no checkpoint yet (the run stopped before its first): starting over")
        resume = False
    if resume:
        states, done = study.restore()
    else:
        if has_checkpoint:
            raise FileExistsError(
                f"{out} already holds a run ({CHECKPOINT}); pass --resume to continue it or choose "
                "another --out"
            )
        states, done = study.init_states(), 0
        study.logs.truncate(0)  # rows of a run that died before its first checkpoint
    study.write_config()
    total = study.num_iters
    bar = None
    board = ScalarBoard(out, config.frameworks)
    board.open(done * study.steps_per_iter * config.envs_per_model)
    episodes = successes = 0
    chunks = 0
    started = time.time()
    saved_at = done if resume else None
    with StopRequests() as stop, mujoco_log_to(os.path.join(out, "mujoco.log")) as mj_log:
        if progress:
            # the first chunk compiles the whole training step first (a minute or two on a
            # CPU); the bar starts after it, so its rate and ETA are those of training alone
            print("compiling the training step ...", flush=True)
        try:
            while done < total:
                # a stop asked for before this chunk (even before the first: no compile)
                if stop.requested is not None:
                    raise StopRequested(stop.requested)
                n = min(config.chunk_iters, total - done)
                new_states, logs = study.chunk_fn(n)(states)
                jax.block_until_ready(new_states)
                # an interrupt while the chunk's logs are written saves the states before the
                # chunk with their own count (resume truncates the logs and the TensorBoard CSVs to
                # it): the new states and their count are taken together, after both
                summary = study.logs.write(logs, done)
                env_steps = (done + n) * study.steps_per_iter * config.envs_per_model
                for framework, scalars in summary["framework_scalars"].items():
                    board.add(framework, env_steps, scalars)
                states, done = new_states, done + n
                chunks += 1
                episodes += summary["episodes"]
                successes += summary["successes"]
                if chunks % config.checkpoint_every == 0 or done == total:
                    study.save(states, done)
                    saved_at = done
                if progress:
                    if bar is None:
                        from tqdm import tqdm

                        bar = tqdm(
                            total=total,
                            initial=done,
                            unit="iter",
                            desc="training",
                            dynamic_ncols=True,
                        )
                    else:
                        bar.update(n)
                    rate = summary["successes"] / max(summary["episodes"], 1)
                    bar.set_postfix(episodes=episodes, last_chunk_success=f"{rate:.2f}")
        except KeyboardInterrupt:
            if saved_at != done:
                study.save(states, done)
            if bar is not None:
                bar.close()
            print(
                f"\ninterrupted: checkpoint of iteration {done}/{total} in {study.checkpoint_path()}; "
                "continue with --resume"
            )
            raise
        finally:
            board.close()
    if bar is not None:
        bar.close()
    return {
        "iterations": done,
        "episodes": episodes,
        "success_rate": successes / max(episodes, 1),
        "seconds": time.time() - started,
        "out": out,
        "mujoco_warnings": mj_log.count,
    }
