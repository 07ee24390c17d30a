"""The thesis's published test results (SPEC section 7; thesis figures 4.12 and 5.x, tables 4.6
and 5.2), quoted beside ours in summary.md. Success = sustained holding, % of 240 cases x 40 seeds.
Missing entries are figures the thesis gives only as plots."""

from __future__ import annotations

# framework -> object type -> success (%)
SUCCESS: dict[str, dict[str, float]] = {
    "epsdelta-full": {"box": 95.4, "cylinder": 93.1, "sphere": 62.3, "all": 83.6},
    "eps-full": {"sphere": 57.1},
    "epsdelta-normal": {"box": 96.8, "cylinder": 93.7, "sphere": 61.3},
    "epsdelta-none": {"box": 90.7, "cylinder": 87.6, "sphere": 53.8},
}

# one-sided paired t-tests: (x, y) -> p of "x above y"
T_TESTS: dict[tuple[str, str], float] = {
    ("epsdelta-full", "delta-full"): 3.1681e-10,
    ("epsdelta-full", "eps-full"): 2.0510e-12,
    ("epsdelta-full", "binary-full"): 0.0,
    ("epsdelta-normal", "epsdelta-full"): 0.2232,
    ("epsdelta-normal", "epsdelta-binary"): 7.0177e-11,
    ("epsdelta-normal", "epsdelta-none"): 1.3087e-46,
}

# the orderings the thesis reports (issue 7's goals), tested in every summary
ORDERINGS: tuple[tuple[str, str], ...] = (
    ("epsdelta-full", "delta-full"),
    ("epsdelta-full", "eps-full"),
    ("epsdelta-full", "binary-full"),
    ("eps-full", "binary-full"),
    ("epsdelta-normal", "epsdelta-full"),
    ("epsdelta-full", "epsdelta-binary"),
    ("epsdelta-normal", "epsdelta-binary"),
    ("epsdelta-binary", "epsdelta-none"),
    ("epsdelta-normal", "epsdelta-none"),
    ("epsdelta-full", "epsdelta-none"),
)
