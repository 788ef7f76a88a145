"""Command profiles: which motion primitives a mouse may use, as data.

* ``pivot``: the seed robot's set, in-place turns between straights at rest.
* ``smooth``: straights with slalom turns: the small search 90, the large 90 and the 180.
* ``diagonal``: ``smooth`` plus 45 and 135 degree turns into and out of diagonals, the
  diagonal-to-diagonal V90 and diagonal straights.
"""

from __future__ import annotations

from dataclasses import dataclass

from planner.commands import Op
from planner.errors import PlannerError


DEFAULT_PROFILE = "pivot"
"""The profile every command uses when none is named: the seed robot's pivot turns."""


class UnknownProfileError(PlannerError, ValueError):
    """A profile name that is not one of :data:`PROFILES`."""


@dataclass(frozen=True)
class Profile:
    """A named set of allowed Ops."""

    name: str
    ops: frozenset[Op]
    description: str = ""

    def allows(self, op: Op) -> bool:
        return op in self.ops

    @property
    def smooth_turns(self) -> tuple[Op, ...]:
        return tuple(op for op in Op if op in self.ops and op.is_turn and not op.is_pivot)


_PIVOT = frozenset({Op.FORWARD, Op.PIVOT_LEFT, Op.PIVOT_RIGHT, Op.PIVOT_AROUND, Op.STOP})
_SMOOTH = frozenset({Op.FORWARD, Op.SEARCH90_LEFT, Op.SEARCH90_RIGHT, Op.TURN90_LEFT,
                     Op.TURN90_RIGHT, Op.TURN180_LEFT, Op.TURN180_RIGHT, Op.STOP})
_DIAGONAL = _SMOOTH | {Op.DIAGONAL, Op.TURN45_LEFT, Op.TURN45_RIGHT, Op.TURN135_LEFT,
                       Op.TURN135_RIGHT, Op.V90_LEFT, Op.V90_RIGHT}

PROFILES: dict[str, Profile] = {
    "pivot": Profile("pivot", _PIVOT, "in-place turns, straights from rest to rest (the seed robot)"),
    "smooth": Profile("smooth", _SMOOTH, "straights, slalom FS90/F90 and F180 turns"),
    "diagonal": Profile("diagonal", _DIAGONAL, "smooth plus F45, F135, FV90 and diagonal straights"),
}


EXTRA_PROFILES: dict[str, Profile] = {
    # kerikun11's StepMapSlalom fast-run graph: the diagonal set without the search turn
    "kerikun-fast": Profile("kerikun-fast", _DIAGONAL - {Op.SEARCH90_LEFT, Op.SEARCH90_RIGHT},
                            "kerikun11's fast-run move set: diagonal without FS90"),
}


def get_profile(profile: str | Profile) -> Profile:
    """The profile named ``profile`` (a Profile passes through)."""
    if isinstance(profile, Profile):
        return profile
    try:
        return PROFILES[profile] if profile in PROFILES else EXTRA_PROFILES[profile]
    except KeyError:
        known = ", ".join([*PROFILES, *EXTRA_PROFILES])
        raise UnknownProfileError(f"unknown profile {profile!r} (known: {known})") from None
