"""Fixtures of the eval tests."""

import json

import pytest

from ._rails import SHORT


@pytest.fixture(scope="session")
def short_rail_json(tmp_path_factory):
    """:data:`SHORT` as a rail file (``--rail``), written once per session."""
    path = tmp_path_factory.mktemp("rail") / "short.json"
    path.write_text(json.dumps(SHORT.to_dict()))
    return path
