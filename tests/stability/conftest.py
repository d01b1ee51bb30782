"""Fixtures of the stability suite; its builders and helpers are in stabkit.py."""

import pytest
from stabkit import ALGORITHMS


@pytest.fixture(params=ALGORITHMS)
def algorithm(request):
    return request.param
