import pytest


@pytest.fixture
def settings(settings):
    """The fleet tests run the backend's Zenoh session (on a free port of 127.0.0.1)."""
    return settings.model_copy(update={"fleet_link": True})
