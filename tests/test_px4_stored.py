"""PX4's stored form: the product's rules (`stored_form`) and the PX4 mock's (`px4_stored`) against
downloads PX4 SITL (main 2026-03) gave for single-item uploads, recorded by hand while writing
tests/test_sitl_px4.py (which checks the same rules against the live firmware)."""
from __future__ import annotations

import math
from dataclasses import asdict

import pytest

from mtsp_mav.adapters.link.stored_form import same_stored
from sitl_mocks.mission_server import Item, px4_stored

NAN = math.nan
LAT, LON = 473977420, 85455940
# (command, frame sent, params sent, z) -> (frame, params) PX4 SITL returned; x, y, z came back as sent
MEASURED = [
    ((22, 6, (3.5, 1.5, 2.5, NAN), 30.0), (6, (0.0, 0.0, 0.0, NAN))),
    ((22, 3, (3.5, 1.5, 2.5, 33.0), 30.0), (6, (0.0, 0.0, 0.0, 33.0))),
    ((178, 2, (1, 10, -1, 0), 0.0), (2, (1, 10, -1, 0))),
    ((16, 6, (2.7, 2.0, 1.5, 45.0), 30.0), (6, (2.7, 2.0, 0.0, 45.0))),
    ((16, 0, (1, 1, 1, 1), 530.0), (5, (1, 1, 0.0, 1))),
    ((17, 6, (3, 2, 5, 9), 30.0), (6, (0.0, 0.0, 5, 9))),
    ((19, 6, (2.5, 3, -5, 1), 30.0), (6, (2.5, 1.0, -5, 1))),
    ((21, 6, (3, 2, 1, 7), 5.0), (6, (0.0, 2, 0.0, 7))),
    ((20, 2, (1, 2, 3, 4), 7.0), (2, (1, 2, 3, 4))),
    ((177, 2, (1, 3, 4, 5), 0.0), (2, (1, 3, 4, 5))),
    ((112, 2, (4, 5, 6, 7), 0.0), (2, (4, 5, 6, 7))),
]


def as_item(cmd, frame, p, z) -> Item:
    return Item(0, frame, cmd, 0, 1, *map(float, p), LAT, LON, float(z))


@pytest.mark.parametrize("sent, got", MEASURED)
def test_mock_and_product_store_as_px4_sitl_did(sent, got):
    cmd, frame, p, z = sent
    want = as_item(cmd, got[0], got[1], z)
    mine = px4_stored(as_item(*sent))
    assert mine.frame == want.frame
    for a, b in zip((mine.param1, mine.param2, mine.param3, mine.param4), got[1]):
        assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b)
    assert same_stored(asdict(as_item(*sent)), asdict(want), "px4")
    rewritten = any(not (a == b or (math.isnan(a) and math.isnan(b))) for a, b in zip(map(float, p), got[1]))
    if rewritten:   # a comparison as sent would call the firmware's own form a failed upload
        assert not same_stored(asdict(as_item(*sent)), asdict(want), "generic")
