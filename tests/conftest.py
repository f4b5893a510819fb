"""Test configuration: deterministic hypothesis examples under CI."""

from __future__ import annotations

import os

from hypothesis import settings

# Locally hypothesis explores new examples on every run; in CI the examples are
# fixed (derandomized) so a submission's result does not depend on luck.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
