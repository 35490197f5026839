"""The first-order prediction of an accuracy table's error statistics and how the measured ones are judged against
it (docs/design.md, Sec. 15): shared by the noise sweep and the mixed study. Nothing here imports a kind."""

PREDICTED_STATISTICS = (
    "predicted_median_rotation_deg",
    "predicted_p95_rotation_deg",
    "predicted_median_translation",
    "predicted_p95_translation",
)
"""The first-order prediction of ERROR_STATISTICS' medians and 95th percentiles (`prediction.prediction_statistics`),
for the same trials."""

MEDIAN_INTERVALS = (
    "median_rotation_low_deg",
    "median_rotation_high_deg",
    "median_translation_low",
    "median_translation_high",
)
"""The distribution-free interval of each measured median (`prediction.median_intervals`)."""
