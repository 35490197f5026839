"""What a call of the compiled path made of its problems: one type, tagged, so that a caller reads one field."""

import enum
from typing import Any, NamedTuple

import numpy as np


class Status(enum.Enum):
    SOLVED = "solved"
    """`T` answers every problem."""
    PARTIAL = "partial"
    """`T` answers every problem but those at `deferred`, which the numpy path answers (`completed`)."""
    DEFERRED = "deferred"
    """The kernel ran and left the problem, or every problem of the batch, to the numpy path."""
    NOT_TAKEN = "not taken"
    """The lean entry does not take these arguments: validate them, then call `estimate_problem`."""


_NO_T = np.empty((0, 4, 4))
_NO_INDEX = np.empty(0, np.intp)


class Outcome(NamedTuple):
    """A kernel call's result (a NamedTuple: the lean entry builds one per call, and it must cost little)."""

    status: Status
    T: np.ndarray = _NO_T  # SOLVED: batch shape + (4, 4); PARTIAL: (B, 4, 4), the rows at `deferred` not set
    deferred: np.ndarray = _NO_INDEX  # PARTIAL: the flat indices of the problems left to the numpy path
    batch_shape: tuple[int, ...] = ()  # PARTIAL: the whole batch's
    arguments: dict[str, Any] = {}  # noqa: RUF012  PARTIAL: the deferred problems alone, as `Estimator.estimate` keywords

    def completed(self, answers: np.ndarray) -> np.ndarray:
        """T of the whole batch with the numpy path's `answers` to the deferred problems (PARTIAL)."""
        self.T[self.deferred] = answers
        return self.T.reshape(*self.batch_shape, 4, 4)


DEFERRED = Outcome(Status.DEFERRED)
NOT_TAKEN = Outcome(Status.NOT_TAKEN)
