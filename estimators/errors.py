"""The two errors every estimator raises instead of returning a wrong answer."""


class InvalidInputError(ValueError):
    """The arrays are malformed: wrong shape, not finite, bad weights or non-unit directions."""


class DegenerateInputError(ValueError):
    """The features are well formed but do not determine a unique rigid transform."""


class IllConditionedWarning(RuntimeWarning):
    """An estimate returned on request (`on_degenerate="warn"`) although the data fix its rotation only poorly;
    the message states the precision they allow."""


class PluginUnavailableError(ImportError):
    """Raised by a plugin whose library is not installed: the registry skips it without a warning."""


def batch_location(bad, batch_shape: tuple[int, ...]) -> str:
    """'problem (i, j) of a batch of shape (..): ' for the first True in `bad`, or '' when unbatched."""
    import numpy as np

    if not batch_shape:
        return ""
    index = tuple(int(i) for i in np.argwhere(bad)[0])
    return f"problem {index} of a batch of shape {batch_shape}: "
