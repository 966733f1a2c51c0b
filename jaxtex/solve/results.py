"""Result codes of solves (one vocabulary for every scene, in the manner of optimistix).

A solve never raises for a diverging or interrupted run: it returns what it computed and
one of these codes; :func:`message` gives the words for people and JSON.
"""

from __future__ import annotations

import enum


class RESULTS(enum.IntEnum):
    """Outcome of a load-stepped solve."""

    successful = 0
    load_step_failed = 1
    interrupted = 2
    nonfinite = 3


_MESSAGES = {
    RESULTS.successful: "completed",
    RESULTS.load_step_failed: "failed: a load step did not converge after all cut-backs",
    RESULTS.interrupted: "interrupted",
    RESULTS.nonfinite: "failed: non-finite state",
}


def message(code: int) -> str:
    """Words for a result code (``"completed"`` for success)."""
    return _MESSAGES[RESULTS(int(code))]
