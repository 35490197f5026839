"""The errors of estimators: the two a caller acts on (bad input, degenerate input) and those of an estimator's own
failure."""


class InvalidInputError(ValueError):
    """The arrays are malformed: wrong shape, not finite, bad weights or non-unit directions."""


class DegenerateInputError(ValueError):
    """The features are well formed but do not determine a unique rigid transform."""


class IllConditionedWarning(RuntimeWarning):
    """An estimate returned on request (`on_degenerate="warn"`) although the data fix its rotation only poorly;
    the message states the precision they allow."""


class KernelNotCheckedWarning(RuntimeWarning):
    """A built-in runs on its numpy (reference) path because its compiled kernel was not checked against the
    sources on disk (`estimators.agreement`): the answers are right, only slower."""


class EstimatorError(RuntimeError):
    """An estimator failed in its own code: not the caller's input, but a bug or a limit of the estimator. The
    message names the estimator and the package it comes from; the original exception is chained (`__cause__`)."""


class EstimatorContractError(EstimatorError):
    """An estimator returned something other than the contract's transforms: shape (..., 4, 4) matching the
    batch, finite, bottom row (0, 0, 0, 1), a proper rotation."""


class EstimatorShapeError(EstimatorContractError):
    """An estimator returned something that is not one 4x4 array per problem: every call will fail alike."""


class UnknownEstimatorError(KeyError):
    """No estimator is registered under the name asked for; the message lists the known ones and suggests the
    closest. A KeyError, as callers of `get` have always caught."""

    def __str__(self) -> str:  # the message itself, not KeyError's repr of it
        return str(self.args[0]) if self.args else ""


class PluginUnavailableError(ImportError):
    """Raised by a plugin whose library is not installed: the registry skips it without a warning."""


def batch_location(bad, batch_shape: tuple[int, ...]) -> str:
    """'problem (i, j) of a batch of shape (..): ' for the first True in `bad`, or '' when unbatched."""
    import numpy as np

    if not batch_shape:
        return ""
    index = tuple(int(i) for i in np.argwhere(bad)[0])
    return f"problem {index} of a batch of shape {batch_shape}: "
