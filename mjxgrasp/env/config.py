"""EnvConfig: every setting of the grasp-refinement episode, in a module of its own.

Both the env (`grasp_env`) and its initialisation stage (`grasp_script`) read it, so it imports
neither of them.
"""

from __future__ import annotations

import dataclasses
import math

from mjxgrasp.constants import PROXIMAL_RANGE
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env import frameworks as fw
from mjxgrasp.physics import check_backend
from mjxgrasp.scene.mjcf import SceneConfig

CLOSE_RULES = ("measured", "squeeze")
CASE_RETRIES = ("redraw", "approach")
KNOCK_TESTS = ("euler-l1", "tilt")


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Every setting of the episode (SPEC sections 2-4); frozen, so no shared mutable defaults."""

    num_envs: int = 3
    physics: str = "auto"  # "c" | "warp" | "mjx" | "auto" (physics.BACKEND_HELP)
    contact_framework: str = "full"
    reward_framework: str = "epsdelta"
    scene: SceneConfig = SceneConfig()
    rewards: fw.RewardConfig = fw.RewardConfig()
    ranges: case_lib.SamplingRanges = case_lib.SamplingRanges()
    bounds: fw.ObservationBounds = fw.ObservationBounds()
    # episode
    control_hz: float = 3.0
    refine_steps: int = 15
    lift_steps: int = 6
    hold_steps: int = 6
    lift_height: float = 0.15
    max_translation_action: float = 0.005  # m per step, wrist frame
    max_rotation_action: float = math.radians(0.5)  # rad per step, wrist frame (rpy)
    max_finger_action: float = math.radians(8.0)  # rad per step, proximal joints
    finger_limit: float = PROXIMAL_RANGE[1]  # the proximal joints' range is [0, pi]
    max_object_shift: float = 0.10  # early end during refine
    max_proximal_angle: float = 3.0  # early end during refine
    # reward: metrics sampled at `chunks_per_step` evenly spaced points of each policy step, the reward
    # is the mean of the last `reward_chunks` (the public code sampled the last ~70 % of each step)
    chunks_per_step: int = 3
    reward_chunks: int = 2
    mu: float = 1.0
    num_cone_edges: int = 4
    # initialisation stage (docs/env.md, "The reset")
    retreat_position: tuple[float, float, float] = (
        0.0,
        0.0,
        0.12,
    )  # the original's waypoint, world
    approach_time: float = 1.0  # s, retreat -> erroneous pose, linear in position
    approach_settle_time: float = 0.2
    # close until contact: "measured" (the public code's: each chunk commands measured angle +
    # increment, 0 once touched; no squeeze) or "squeeze" (the project's variant: the command
    # advances until touch, then contact_squeeze more); grasp_script.CLOSE_RULES
    close_rule: str = "measured"
    close_speed: float = 2.0  # rad/s: the public code's 0.1 rad per 20 Hz loop
    close_chunk_time: float = 0.05  # s per close chunk (the public code's 20 Hz loop)
    # the close's time-out (the public code's: 6 s); it never binds on training draws: on 300 of
    # them (seed 1, studies/thesis-reset/close_time.py) the close stopped within 1.35 s
    close_max_time: float = 2.0
    # added to a touching finger's target once the close ends; 0 as the public code's final reset
    # (tighten_incr = 0). configs/squeezed-reset.toml: 0.4 rad, which drives a stalled finger to
    # its effort limit (finger_kp 10 x 0.4 > finger_effort 2 N m)
    contact_squeeze: float = 0.0
    settle_time: float = 0.5  # the public code's wait_until_grasp_stabilizes
    max_reset_tries: int = 3  # training resets: a retry draws a new wrist error
    # a test case knocked over at reset: "redraw" (the public code's reset_world) draws a new
    # wrist error of the same two L2 norms on the same object (cases.redraw_error), deterministic
    # in the case and the try; "approach" (the project's variant) keeps the error and varies the
    # approach (grasp_script.ApproachVariation: the path bows up to `retry_max_bow` m per axis
    # at its midpoint and takes `retry_min_pace`..1 of the approach time). Tries in all, the
    # first included (the public code redraws without a limit)
    case_retry: str = "redraw"
    case_reset_tries: int = 21
    retry_max_bow: float = 0.03
    retry_min_pace: float = 0.4
    # knocked over: moved more than reset_max_shift (1.5 x the z error limit) or turned more
    # than reset_max_turn; "euler-l1" (the public code's: the L1 norm of the sxyz Euler angles'
    # change, every object) or "tilt" (the project's variant: the z axis's tilt, spheres exempt)
    knock_test: str = "euler-l1"
    reset_max_shift: float = 0.075
    reset_max_turn: float = math.radians(80.0)
    error_candidates: int = 16  # wrist-error draws per reset for the ground-clearance rejection
    # success: object off the ground and mount and raised at least this much above its start
    lift_success_height: float = 0.02
    # blow-up detection
    max_abs_position: float = 5.0
    max_speed: float = 50.0

    def __post_init__(self) -> None:
        fw.check_contact_framework(self.contact_framework)
        fw.check_reward_framework(self.reward_framework)
        check_backend(self.physics)  # resolved when the env is built, not here: no device yet
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {self.num_envs}")
        for name, value, valid in (
            ("close_rule", self.close_rule, CLOSE_RULES),
            ("case_retry", self.case_retry, CASE_RETRIES),
            ("knock_test", self.knock_test, KNOCK_TESTS),
        ):
            if value not in valid:
                raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")
        if self.max_reset_tries < 1 or self.case_reset_tries < 1:
            raise ValueError(
                "max_reset_tries and case_reset_tries must be >= 1, got "
                f"{self.max_reset_tries} and {self.case_reset_tries}"
            )
        if not 0.0 < self.retry_min_pace <= 1.0 or self.retry_max_bow < 0.0:
            raise ValueError(
                "retry_min_pace must be in (0, 1] and retry_max_bow >= 0, got "
                f"{self.retry_min_pace} and {self.retry_max_bow}"
            )
        if not 1 <= self.reward_chunks <= self.chunks_per_step:
            raise ValueError(
                f"reward_chunks must be in [1, chunks_per_step={self.chunks_per_step}], "
                f"got {self.reward_chunks}"
            )

    @property
    def episode_length(self) -> int:
        return self.refine_steps + self.lift_steps + self.hold_steps
