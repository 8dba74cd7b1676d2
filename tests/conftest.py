"""Shared fixtures."""

import pytest
from hypothesis import settings

from intentsim.models import model_path
from intentsim.systems.prosthesis.scene import load_scene

# Invariants are checked, never timed: a slow CI machine (or the first call of a
# cold import) must not turn a property test into a deadline failure.
settings.register_profile("intentsim", deadline=None)
settings.load_profile("intentsim")


@pytest.fixture(scope="session")
def scene():
    """The paper's four-item scene (models/prosthesis_scene.yaml)."""
    return load_scene(model_path("prosthesis_scene.yaml"))
