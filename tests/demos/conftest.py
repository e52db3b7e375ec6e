"""Fixtures of the demos tests."""

import pytest

from ringrail.demos import save_demos

from .helpers import make_set


@pytest.fixture
def saved(tmp_path):
    """A small synthetic set and the HDF5 file it was saved to."""
    ds = make_set()
    path = tmp_path / "demos.h5"
    save_demos(ds, path)
    return ds, path
