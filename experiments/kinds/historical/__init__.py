"""The `historical-svd` kind: candidate defects of a 1991 SVD implementation (`estimators/historical/`) run on the
Table 3 protocol beside a correct solve, to ask which, if any, gives the paper's published SVD column."""

from dataclasses import dataclass, field

from ...table3.protocol import PARAMETERS
from ...table3.protocol import Settings as Table3Settings
from .. import Kind


@dataclass(frozen=True)
class HistoricalStudy:
    reference: str = "dq"  # the correct joint solve the variants are paired with (the published DQ column's)

    def problems(self) -> list[tuple[str, str]]:
        return []


@dataclass(frozen=True)
class Settings(Table3Settings):
    """The Table 3 protocol's keys (the same draws for the same seed) and the reference estimator."""

    historical: HistoricalStudy = field(default_factory=HistoricalStudy)


KIND = Kind(
    name="historical-svd",
    settings=Settings,
    tables={
        "sd": (
            "estimator",
            "n_points",
            "trials",
            "failed",
            "failures",
            *(f"sd_{p}" for p in PARAMETERS),
            *(f"sd_{p}_{end}" for p in PARAMETERS for end in ("low", "high")),
            *(f"ratio_{p}" for p in PARAMETERS),
            *(f"ratio_{p}_{end}" for p in PARAMETERS for end in ("low", "high")),
        ),
    },
    order=40,
    package=__name__,
)
