"""The study's (reward, contact) framework pairs and the names train.py accepts (SPEC section 5)."""

from __future__ import annotations

FRAMEWORKS: dict[str, tuple[str, str]] = {
    "epsdelta-full": ("epsdelta", "full"),
    "delta-full": ("delta", "full"),
    "eps-full": ("eps", "full"),
    "binary-full": ("binary", "full"),
    "epsdelta-normal": ("epsdelta", "normal"),
    "epsdelta-binary": ("epsdelta", "binary"),
    "epsdelta-none": ("epsdelta", "none"),
}
GROUPS: dict[str, tuple[str, ...]] = {
    "all": tuple(FRAMEWORKS),
    "rewards": ("epsdelta-full", "delta-full", "eps-full", "binary-full"),
    "contacts": ("epsdelta-full", "epsdelta-normal", "epsdelta-binary", "epsdelta-none"),
}


def parse_frameworks(spec: str | list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """'all', 'rewards', 'contacts', a framework name, or a comma-separated list of those.

    Returns the framework names in the study's order, each once; raises ValueError naming the
    unknown entry and listing every valid name.
    """
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    chosen: list[str] = []
    for raw in items:
        name = raw.strip()
        if not name:
            continue
        if name in GROUPS:
            chosen.extend(GROUPS[name])
        elif name in FRAMEWORKS:
            chosen.append(name)
        else:
            raise ValueError(
                f"unknown framework {name!r}; valid: {', '.join(FRAMEWORKS)} "
                f"or the groups {', '.join(GROUPS)} (comma-separated lists allowed)"
            )
    if not chosen:
        raise ValueError("no framework given; valid: " + ", ".join([*FRAMEWORKS, *GROUPS]))
    return tuple(name for name in FRAMEWORKS if name in set(chosen))
