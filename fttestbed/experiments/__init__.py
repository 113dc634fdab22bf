"""Experiments: failure-injection campaigns."""

from __future__ import annotations

from .campaign import (
    done_keys,
    JOINT_POOLS,
    MODES,
    run_campaign,
    summarize,
    Trial,
    trial_failure,
)

__all__ = [
    "done_keys",
    "JOINT_POOLS",
    "MODES",
    "run_campaign",
    "summarize",
    "Trial",
    "trial_failure",
]
