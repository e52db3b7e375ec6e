"""Fixtures of the eval tests."""

import pytest

from ._rails import SHORT_JSON


@pytest.fixture(scope="session")
def short_rail_json():
    """The short rail's file (``--rail``); tests only read it."""
    return SHORT_JSON
