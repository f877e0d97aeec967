"""The RLlib command's cluster connection and default batch (no Ray needed)."""

from __future__ import annotations

import pytest

from uuv_env.integrations.ray_cluster import connect, episode_steps


class _Ray:
    def __init__(self, error=None):
        self.error, self.calls = error, []

    def init(self, **kw):
        self.calls.append(kw)
        if self.error is not None:
            raise self.error


class AuthenticationError(Exception):
    """Stands in for Ray's own authentication error class."""


@pytest.mark.parametrize("error", [ConnectionError("refused"), AuthenticationError("bad token")])
def test_a_refused_cluster_connection_prints_the_token_hint(error):
    """Catches Ray 2.60's token authentication failing with a bare traceback."""
    with pytest.raises(SystemExit, match="RAY_AUTH_MODE=token.*auth_token"):
        connect(_Ray(error), "10.0.0.1:6379")


def test_other_errors_and_local_starts_are_not_disguised():
    """Catches the hint hiding an unrelated error, or a local start's failure."""
    with pytest.raises(ValueError):
        connect(_Ray(ValueError("bad option")), "auto")
    with pytest.raises(ConnectionError):
        connect(_Ray(ConnectionError("no local ray")), None)
    ray = _Ray()
    connect(ray, None)
    assert ray.calls == [{"address": None, "include_dashboard": False}]


def test_the_default_batch_holds_whole_episodes():
    """Catches a default batch too small for one episode to end (no formation error reported)."""
    assert episode_steps("keep-v1", {}) == 900
    assert episode_steps("keep-v1", {"decision_period": 0.5, "num_envs": 10}) == 180
