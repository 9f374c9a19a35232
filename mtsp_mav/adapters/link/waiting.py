"""Waiting with a timeout that never hides a cancellation.

Python 3.11's `asyncio.wait_for` runs what it waits for as a task of its own and can swallow a
cancellation that arrives just as that task completes (cpython#86296; 3.12 rewrote it on
`asyncio.timeout`). Under load that lost the cancel of an upload's overall bound: an upload to a
peer asking for an item every 10 ms then never ended. `asyncio.timeout` waits in the caller's
own task, where a cancellation is always delivered: the link's transfers, commands and parameters
and the supervisor's planner budget wait through here.

Not yet the station's `wait_for` / `wait_vehicle`: as a task of its own the wait also lets the loop
take in what has arrived before its first look, which the stepped clock's barrier depends on, and
moving them changed how runs on the mocks unfold (a catch by report judged 3.7 m from the truth
with a 2 m capture radius in tests/test_loop_regressions.py, within the allowances of catch.py).
"""
from __future__ import annotations

import asyncio
from typing import Any, Awaitable, TypeVar

T = TypeVar("T")


async def within(aw: Awaitable[T], timeout_s: float) -> T:
    """`aw`'s result, or TimeoutError after `timeout_s`; a cancellation from outside always passes."""
    async with asyncio.timeout(timeout_s):
        return await aw


async def next_within(q: asyncio.Queue, timeout_s: float) -> Any | None:
    """The queue's next item, or None after `timeout_s`."""
    try:
        return await within(q.get(), timeout_s)
    except TimeoutError:
        return None


async def cancelled(task: asyncio.Task, retry_s: float = 0.5) -> None:
    """Cancel `task` and wait until it has ended, cancelling it again every `retry_s` while it runs
    on: a cancellation lost in the race above, or swallowed by code it calls, must not leave a
    Ctrl-C unanswered. Whatever the task ended with is left on it."""
    while not task.done():
        task.cancel()
        await asyncio.wait({task}, timeout=retry_s)
