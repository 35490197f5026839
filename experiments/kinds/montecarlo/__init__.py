"""The `monte-carlo` kind: the Table 3 protocol, point sets x noise draws per size, the sd of each parameter."""

from ...table3.protocol import PARAMETERS, Settings
from .. import Kind

KIND = Kind(
    name="monte-carlo",
    settings=Settings,
    tables={
        "sd": (
            "estimator",
            "n_points",
            "sd_x",
            "sd_y",
            "sd_z",
            "sd_theta_deg",
            "pooled_sd_x",
            "pooled_sd_y",
            "pooled_sd_z",
            "pooled_sd_theta_deg",
            *(f"expected_sd_{p}" for p in PARAMETERS),
            *(f"sd_{p}_{end}" for p in PARAMETERS for end in ("low", "high")),
            *(f"predicted_sd_{p}" for p in PARAMETERS),
            *(f"first_order_{what}_{p}" for p in PARAMETERS for what in ("p", "low", "high")),
        ),
        "agreement": (
            "estimator",
            "n_points",
            "reference",
            "max_translation_difference",
            "max_rotation_difference_deg",
        ),
        "limits": (
            "method",
            "n_points",
            "parameter",
            "published",
            "limit",
            "expected_at_limit",
            "probability_at_most",
            "probability_holm",
        ),
        "seeds": ("n_points", "parameter", "estimator", "seeds", "value", "mean", "sd", "low", "high"),
    },
    order=10,
    package=__name__,
)
