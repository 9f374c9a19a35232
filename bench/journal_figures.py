"""Figures more than one benchmark reads from a run's journal."""
from __future__ import annotations


def confirmation_waits(records: list[dict]) -> list[float]:
    """Mission seconds from each catch's pass (the `catch` record's time) to the end of the pursuit that
    made it, the time a pursuing vehicle stays on its target after the pass (0 when the pursuit ended
    at a fix before the one the confirmation put the pass at)."""
    passed = {r["target"]: r["t"] for r in records if r["event"] == "catch"}
    return [max(0.0, r["t"] - passed[r["target"]]) for r in records
            if r["event"] == "pursuit" and not r["begin"] and r["target"] in passed]
