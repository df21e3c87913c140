"""What a test does when something it needs is not built or not installed: a plain `pytest`
skips it, naming the command that builds it; under `make test`, which sets RIG_REQUIRE_BUILD=1
after building everything, it fails instead, so a green `make test` has run every test across the
boundary (firmware binaries, the Cortex-M3 image, the tools scripts/setup installs)."""
import os

import pytest

REQUIRE_ENV = "RIG_REQUIRE_BUILD"


def required() -> bool:
    return os.environ.get(REQUIRE_ENV, "") not in ("", "0")


def missing(reason: str):
    """Skips the test, or fails it under RIG_REQUIRE_BUILD=1 (make test)."""
    if required():
        pytest.fail(f"{reason} ({REQUIRE_ENV}=1: make test builds and installs it first)",
                    pytrace=False)
    pytest.skip(reason)
