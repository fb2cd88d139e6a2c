"""The exceptions and warnings a run reports to its caller (light: no numerical imports)."""

from __future__ import annotations


class SimulationError(RuntimeError):
    """The run stopped before its end time; the message says where and why."""


class RunOutputError(SimulationError):
    """An output could not be written (a full disk, a removed directory); the run stopped."""


class RunInterrupted(RuntimeError):
    """The run was asked to stop (SIGINT / SIGTERM) and left a checkpoint to resume from."""


class RunWarning(UserWarning):
    """Something the user should know about a run that did not stop it (e.g. a deleted frame)."""
