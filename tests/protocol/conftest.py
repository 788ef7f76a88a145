"""Hypothesis profiles for the protocol tests.

The default run keeps tests/protocol under a minute. ``HYPOTHESIS_PROFILE=long`` (any path), or
``pytest tests/protocol --hypothesis-profile=long``, runs 100x more examples. Nothing here loads
a profile globally, so other folders' tests keep their own settings.
"""

from hypothesis import settings

settings.register_profile("long", max_examples=10_000, deadline=None)
