"""Fixtures for the AS tests: a local mock of an OpenAI-compatible chat API answering from a queue,
and the tiny trained run."""

from __future__ import annotations

import pytest

from tests.chat_mock import ChatMock
from tests.deploy.conftest import tiny_run  # noqa: F401  (fixture)
from tests.rl.conftest import lift_file  # noqa: F401  (fixture)


@pytest.fixture()
def chat():
    mock = ChatMock()
    yield mock
    mock.close()
