"""Test session set-up: MAVLink 2 before anything imports pymavlink (see mtsp_mav/__init__.py)."""
import os
import tempfile

os.environ["MAVLINK20"] = "1"
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ["MTSP_MAV_STATE_DIR"] = tempfile.mkdtemp(prefix="mtsp-mav-state-")   # signing timestamps: not ~

import socket   # noqa: E402

import pytest   # noqa: E402

KINDS = ("udp", "subprocess", "sitl")   # what a test module declares in its pytestmark; the rest are unit tests


def pytest_collection_modifyitems(config, items):
    """Every test that is not marked udp, subprocess or sitl is a unit test (`-m unit`: the fast tier)."""
    for item in items:
        if not any(item.get_closest_marker(k) for k in KINDS):
            item.add_marker(pytest.mark.unit)


def _no_network(*_args, **_kwargs):
    raise RuntimeError("a unit test used a network socket: mark its module udp (pytestmark = pytest.mark.udp)")


@pytest.fixture(autouse=True)
def _unit_tests_stay_off_the_network(request, monkeypatch):
    """A unit test that binds, connects or sends on a socket fails: the markers say what they claim."""
    if request.node.get_closest_marker("unit") is not None:
        for name in ("bind", "connect", "connect_ex", "sendto"):
            monkeypatch.setattr(socket.socket, name, _no_network)
    yield
