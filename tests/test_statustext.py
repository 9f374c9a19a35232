"""STATUSTEXT reassembly against hand-made chunk sequences (PX4's, measured on SITL, and others)."""
from __future__ import annotations

from mtsp_mav.adapters.link.statustext import reassemble

FIRST = "Arming denied: Resolve system health failures firs"   # 50 bytes, as PX4 SITL sent it


def feed(chunks):
    pending, out = None, []
    for text_id, seq, raw in chunks:
        pending, done = reassemble(pending, text_id, seq, raw)
        out += done
    return pending, out


def test_px4_long_text_with_id_zero_is_joined_and_its_tab_dropped():
    assert len(FIRST.encode()) == 50
    pending, out = feed([(0, 0, FIRST), (0, 1, "t\t"), (1, 0, "Preflight Fail: heading estimate not stable")])
    assert out == [FIRST + "t", "Preflight Fail: heading estimate not stable"] and pending is None


def test_three_chunks_and_short_texts_pass_through():
    a, b = "x" * 50, "y" * 50
    assert feed([(7, 0, a), (7, 1, b), (7, 2, "z")]) == (None, [a + b + "z"])
    assert feed([(0, 0, "short"), (0, 0, "again")]) == (None, ["short", "again"])


def test_a_full_text_whose_continuation_never_comes_is_released_by_the_next():
    full = "w" * 50
    pending, out = feed([(3, 0, full)])
    assert out == [] and pending is not None
    assert feed([(3, 0, full), (4, 0, "next")]) == (None, [full, "next"])
    # a chunk of another text id does not continue it
    assert feed([(3, 0, full), (5, 1, "stray")]) == (None, [full, "stray"])
