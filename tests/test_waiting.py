"""Timed waits never hide a cancellation (`link/waiting.py`). The race is built by hand: the item
the wait is for arrives in the same loop iteration as the cancel. Python 3.11's wait_for returns
the item and the cancel is lost (cpython#86296), which let an upload run past its overall bound."""
from __future__ import annotations

import asyncio

import pytest

from mtsp_mav.adapters.link.waiting import cancelled, next_within, within


def _cancel_as_the_item_arrives(wait) -> tuple[bool, int]:
    """(whether the waiting task ended cancelled, the items left in the queue)."""
    async def go():
        q: asyncio.Queue = asyncio.Queue()
        task = asyncio.create_task(wait(q))
        await asyncio.sleep(0)          # the task now waits on the queue
        q.put_nowait("item")            # its wait completes ...
        task.cancel()                   # ... as it is cancelled
        try:
            await task
        except asyncio.CancelledError:
            return True, q.qsize()
        return False, q.qsize()
    return asyncio.run(go())


def test_the_race_loses_the_cancel_with_asyncio_wait_for():
    """The defect itself, so the test below is known to build the race (3.11: the cancel is lost)."""
    import sys
    if sys.version_info >= (3, 12):
        pytest.skip("wait_for is built on asyncio.timeout from Python 3.12 on")
    cancelled, _ = _cancel_as_the_item_arrives(lambda q: asyncio.wait_for(q.get(), 10.0))
    assert not cancelled


@pytest.mark.parametrize("wait", [lambda q: next_within(q, 10.0), lambda q: within(q.get(), 10.0)])
def test_a_cancel_that_meets_the_item_still_cancels_and_the_item_stays_queued(wait):
    assert _cancel_as_the_item_arrives(wait) == (True, 1)


def test_a_timeout_is_none_for_a_queue_and_timeout_error_for_anything_else():
    async def go():
        q: asyncio.Queue = asyncio.Queue()
        assert await next_within(q, 0.01) is None
        with pytest.raises(TimeoutError):
            await within(asyncio.Event().wait(), 0.01)
        q.put_nowait(5)
        assert await next_within(q, 0.01) == 5
        assert await within(asyncio.sleep(0, "done"), 1.0) == "done"
    asyncio.run(go())


def test_a_task_that_swallows_a_cancel_is_cancelled_again_until_it_ends():
    """As a lost cancel in wait_for does, the task below takes the first cancel and waits on: Ctrl-C
    (runner.supervise) and the end of a run (starts beside the loop) still end it."""
    async def go():
        taken = []

        async def stubborn():
            try:
                await asyncio.Event().wait()
            except asyncio.CancelledError:
                taken.append("first cancel swallowed")
            await asyncio.Event().wait()
        task = asyncio.create_task(stubborn())
        await asyncio.sleep(0)
        await asyncio.wait_for(cancelled(task, retry_s=0.01), 10.0)
        return task.cancelled(), taken
    assert asyncio.run(go()) == (True, ["first cancel swallowed"])


def test_cancelling_a_finished_task_leaves_its_result():
    async def go():
        task = asyncio.create_task(asyncio.sleep(0, "done"))
        await task
        await cancelled(task)
        return task.result()
    assert asyncio.run(go()) == "done"

