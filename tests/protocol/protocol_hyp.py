"""Example counts for the protocol's hypothesis tests: ``examples(n)`` is n, or 100n when long."""

import os

from hypothesis import settings


def scale() -> int:
    long_run = os.environ.get("HYPOTHESIS_PROFILE") == "long" or settings.get_current_profile_name() == "long"
    return 100 if long_run else 1


def examples(n: int) -> int:
    return n * scale()


def fast(n: int) -> settings:
    """Settings for a property test: n examples (100n when long), no deadline."""
    return settings(max_examples=examples(n), deadline=None)
