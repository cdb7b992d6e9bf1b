"""Fixtures shared by the Python tests."""

import pytest
import torch


@pytest.fixture
def one_torch_thread():
    """Small nets: one intra-op thread is faster and does not fight other processes for the cores.

    Use with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``; restores the count after.
    """
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
