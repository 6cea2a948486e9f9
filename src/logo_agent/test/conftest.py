"""Fixtures shared by logo_agent's tests."""
import pytest


def _record_backend_calls(rollout, events):
    """Log ('send', i) / ('receive', i) of each split-step env's backend; calls still run."""
    for i, inner in enumerate(rollout.split):
        backend = inner.backend

        def send(command, _i=i, _send=backend.send):
            events.append(('send', _i))
            _send(command)

        def receive(_i=i, _receive=backend.receive):
            events.append(('receive', _i))
            return _receive()

        backend.send, backend.receive = send, receive


@pytest.fixture
def record_backend_calls():
    """Return ``record(rollout, events)``, which logs the backend calls of a rollout."""
    return _record_backend_calls
