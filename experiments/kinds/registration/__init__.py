"""The `registration` kind: Every estimator inside every ICP front-end."""

from dataclasses import dataclass, field
from typing import Literal

from ...shared_settings import Motion, Noise
from .. import Kind

OWN_KISS_ICP = "kiss-icp (own registration)"
"""The estimator column of kiss-icp's own registration, run as a peer beside the front-ends."""

OWN_KISS_ICP_VARIANT = "kiss-icp-own"
"""The front-end name a config lists for kiss-icp's own registration (`VARIANTS`)."""


@dataclass(frozen=True)
class Variant:
    """A front-end as a study names it: the front-end (`frontends.FRONTENDS`), the options that make it this
    variant, and which of the study's settings it takes."""

    frontend: str
    options: tuple[tuple[str, object], ...] = ()
    seeded: bool = True  # it draws random numbers (sampling, RANSAC), so it takes the experiment's seed
    gated: bool = True  # it takes the study's initial pair gate
    global_start: bool = False  # it starts from the identity through global registration, with the feature voxel
    # A peer's own registration instead of each estimator inside the front-end: the estimator column of its rows,
    # whose front-end column is `frontend`, the front-end it is the peer of.
    own_registration: str = ""

    def row_frontend(self, name: str) -> str:
        """The front-end column of the rows of this variant, which a config lists as `name`."""
        return self.frontend if self.own_registration else name


VARIANTS = {
    "kdtree": Variant("kdtree"),
    "kdtree+normals": Variant("kdtree", (("normals", True),)),
    "open3d": Variant("open3d"),
    "open3d+global": Variant("open3d", (("global_registration", True),), global_start=True),
    "kiss-icp": Variant("kiss-icp", seeded=False, gated=False),  # kiss-icp draws no random numbers
    OWN_KISS_ICP_VARIANT: Variant("kiss-icp", seeded=False, gated=False, own_registration=OWN_KISS_ICP),
}
"""Every front-end variant a config may name: the one table the config check, the run and the report read."""


@dataclass(frozen=True)
class RegistrationStudy:
    """Every estimator inside every ICP front-end on scan pairs, from a perturbed or a global start."""

    dataset: Literal["stanford-bunny", "small-gicp", "3dmatch-demo", "synthetic"] = "synthetic"
    pairs: list[str] = field(default_factory=list)  # bunny pairs as "target<-source"
    frontends: list[Literal[tuple(VARIANTS)]] = field(  # type: ignore[valid-type]  # the table's names
        default_factory=lambda: ["kdtree", "kdtree+normals", "open3d", "kiss-icp", OWN_KISS_ICP_VARIANT]
    )
    start: Literal["perturbed", "identity"] = "perturbed"
    perturbation_deg: float = 10.0  # about a random axis through the source centroid
    perturbation: float = 0.01  # translation in a random direction, in the data's units
    max_iterations: int = 200
    tolerance: float = 1e-5
    voxel: float = 0.0  # source downsampling (kdtree, open3d) and kiss-icp's voxel; 0: each front-end's default
    gate: float = 0.0  # initial pair gate of kdtree and open3d; 0: a quarter of the target's extent
    feature_voxel: float = 0.0  # FPFH voxel for open3d+global; 0: 2% of the extent
    success_rotation_deg: float = 1.0
    success_translation: float = 0.002
    history_pair: str = ""  # the pair whose per-iteration errors are kept (default: the first)
    synthetic_points: int = 20000  # synthetic: surface samples per view

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if self.dataset == "stanford-bunny" and not self.pairs:
            out.append(("pairs", "at least one bunny pair such as 'bun000<-bun045'"))
        if not self.frontends or len(set(self.frontends)) < len(self.frontends):
            out.append(("frontends", "at least one front-end, each once"))
        if any("<-" not in pair for pair in self.pairs):
            out.append(("pairs", "pairs written 'target<-source'"))
        if self.max_iterations < 1 or self.success_rotation_deg <= 0 or self.success_translation <= 0:
            out.append(("max_iterations", "positive iteration counts and success thresholds"))
        return out


@dataclass(frozen=True)
class Settings:
    """The config keys of a registration experiment beside the common ones."""

    # Only the synthetic pair has a motion and noise (on its target): for the scan datasets they are None, so their
    # effective config holds no section the experiment does not read.
    motion: Motion | None = None
    noise: Noise | None = None
    registration: RegistrationStudy = RegistrationStudy()

    def __post_init__(self) -> None:
        if self.registration.dataset == "synthetic":  # the defaults, filled in as for any other section
            object.__setattr__(self, "motion", self.motion or Motion())
            object.__setattr__(self, "noise", self.noise or Noise())

    def datasets(self) -> tuple[str, ...]:
        """The measured datasets (`datasets.DATASETS`) the experiment reads: a run without them is skipped."""
        return () if self.registration.dataset == "synthetic" else (self.registration.dataset,)

    def problems(self) -> list[tuple[str, str]]:
        given = [name for name in ("motion", "noise") if getattr(self, name) is not None]
        if self.registration.dataset != "synthetic" and given:
            return [(given[0], f"no [{given[0]}] section: only the synthetic dataset reads one")]
        return []


RETIRED = {
    "registration.kiss_icp_own": f"kiss-icp's own registration is a front-end name now: list {OWN_KISS_ICP_VARIANT!r} "
    "in [registration] frontends (or leave it out) and remove kiss_icp_own",
}
"""Keys a config no longer has, with what to write instead (`config.load` says so)."""


def upgraded(data: dict) -> dict:
    """A registration config as recorded in provenance before `RETIRED`: `kiss_icp_own` becomes the front-end
    name, and a scan dataset's unread motion and noise are dropped, so that older result sets still report."""
    study = dict(data.get("registration", {}))
    if "kiss_icp_own" not in study:  # today's keys
        return data
    if study.pop("kiss_icp_own") and OWN_KISS_ICP_VARIANT not in study["frontends"]:  # a record has every key
        study["frontends"] = [*study["frontends"], OWN_KISS_ICP_VARIANT]
    unread = () if study["dataset"] == "synthetic" else ("motion", "noise")
    return {key: value for key, value in data.items() if key not in unread} | {"registration": study}


KIND = Kind(
    name="registration",
    settings=Settings,
    tables={
        "runs": (
            "pair",
            "frontend",
            "estimator",
            "status",
            "converged",
            "iterations",
            "rotation_error_deg",
            "translation_error",
            "success",
            "ignored",
            "failures",
            "wall_s",
        ),
        "history": ("pair", "frontend", "estimator", "iteration", "pairs", "rotation_error_deg", "translation_error"),
    },
    order=90,
    package=__name__,
)
