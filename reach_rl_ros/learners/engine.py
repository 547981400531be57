"""What an engine port of the trial loop reads from a batch of learners.

:class:`~reach_rl_ros.learners.batch.LearnerBatch` runs its trials in numpy; an engine port
(such as :mod:`reach_rl_ros.learners.compiled`) runs the same loop another way. A port depends
on this protocol, not on LearnerBatch, so ``learners.batch`` may import a port (lazily, when it
is chosen) without either module importing the other at load time or for type checking. The
state a port changes is reached only through the core's public doors for it:
:meth:`QField.learner_journal <reach_rl_ros.core.qfield.QField.learner_journal>` (weights and
undo journal) and :meth:`NormalStreams.learner_stream
<reach_rl_ros.core.actions.NormalStreams.learner_stream>` /
:meth:`~reach_rl_ros.core.actions.NormalStreams.set_position` (random streams).

This module needs numpy only, so it can be imported (and a batch checked against the
protocol) where the port's own libraries are missing.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

from reach_rl_ros.config import (
    ActionConfig,
    KernelConfig,
    LearningConfig,
    PathLimitConfig,
    RewardConfig,
)
from reach_rl_ros.core.actions import NormalStreams
from reach_rl_ros.core.kernels import KernelLayout
from reach_rl_ros.core.qfield import QField
from reach_rl_ros.envs.base import Environment


@runtime_checkable
class EngineBatch(Protocol):
    """Exactly what an engine port reads from a batch (read-only: it writes only the arrays
    that ``q`` and ``streams`` hand out, and the records it is given)."""

    @property
    def env(self) -> Environment:
        """The task every learner of the batch runs on."""
        ...

    @property
    def n(self) -> int:
        """The number of learners."""
        ...

    @property
    def dims(self) -> int:
        """The dimension of the learners' space (``env.dims``)."""
        ...

    @property
    def layouts(self) -> Sequence[KernelLayout]:
        """Each learner's kernel centres and radii (learner b's kernel k is its row k)."""
        ...

    @property
    def q(self) -> QField:
        """The weights and undo journals of all learners."""
        ...

    @property
    def streams(self) -> NormalStreams:
        """The learners' random normal streams."""
        ...

    @property
    def action(self) -> ActionConfig: ...

    @property
    def learning(self) -> LearningConfig: ...

    @property
    def reward(self) -> RewardConfig: ...

    @property
    def limit_config(self) -> PathLimitConfig: ...

    @property
    def kernels_config(self) -> KernelConfig: ...
