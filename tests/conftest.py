"""Shared fixtures. openseespy's bundled liblapack cannot find libblas on these machines: preload
its libraries before any test imports it."""

from __future__ import annotations

import pytest

from bearing_model._opensees import preload

preload()


@pytest.fixture
def group2():
    from bearing_model import load_bearing

    return load_bearing("table2.5-group2")
