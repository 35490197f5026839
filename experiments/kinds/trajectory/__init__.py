"""The `trajectory` kind: real SLAM and odometry estimates aligned to their ground truth by every estimator, in
each of evo's alignment modes that applies, with evo's APE beside (docs/design.md, "The trajectory-alignment
experiment")."""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from .. import Kind

Mode = Literal["none", "se3", "sim3", "scale", "origin"]
"""evo's alignment modes, as `trajectories.alignment.MODES` names them (kept here as a literal so that loading a
config imports no estimator; tests/test_trajectory_kind.py checks the two agree)."""

FITTED = ("se3", "sim3", "scale")
"""The modes whose alignment is a least-squares fit, solved by an estimator; `none` and `origin` fit nothing."""

NO_FIT = "(no fit)"
"""The estimator column of a mode that fits nothing: one row, whatever the estimators."""


@dataclass(frozen=True)
class Pair:
    """A reference and an estimate, named relative to the `trajectories` data folder, and the modes that apply."""

    name: str = ""
    reference: str = ""
    estimate: str = ""
    format: Literal["kitti", "tum"] = "tum"
    times: str = ""  # a KITTI times file timing both (then they are associated by time); empty: frame by frame
    modes: list[Mode] = field(default_factory=lambda: ["se3"])
    figure_mode: str = ""  # the mode the figure draws; empty: the first fitted mode listed

    @property
    def shown_mode(self) -> str:
        return self.figure_mode or next((m for m in self.modes if m in FITTED), self.modes[0])

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if not (self.name and self.reference and self.estimate):
            out.append(("name", "a name, a reference file and an estimate file"))
        if not self.modes or len(set(self.modes)) < len(self.modes):
            out.append(("modes", "at least one alignment mode, each once"))
        if self.figure_mode and self.figure_mode not in self.modes:
            out.append(("figure_mode", f"one of the pair's modes ({', '.join(self.modes)})"))
        files = [name for name in (self.reference, self.estimate, self.times) if name]
        if any(Path(name).name != name or name in (".", "..") for name in files):
            out.append(("reference", "plain file names inside the trajectories data folder, without a path"))
        if self.times and self.format != "kitti":
            out.append(("times", "no times file: only a KITTI file lacks timestamps"))
        return out


@dataclass(frozen=True)
class TrajectoryStudy:
    """The pairs, and how the aligner is timed and the figure drawn."""

    pairs: list[Pair] = field(default_factory=list)
    max_diff: float = 0.01  # seconds: timestamps further apart are no match (evo's default)
    repeats: int = 5  # the estimator's call is timed this many times; the median is kept
    figure_points: int = 1000  # the figure draws about this many poses of a trajectory at most (every k-th)

    def problems(self) -> list[tuple[str, str]]:
        out = []
        names = [pair.name for pair in self.pairs]
        if not names or len(set(names)) < len(names):
            out.append(("pairs", "at least one pair, each with its own name"))
        if self.repeats < 1 or self.figure_points < 2 or self.max_diff <= 0:
            out.append(("repeats", "at least one repeat, at least two figure_points and a positive max_diff"))
        return out


@dataclass(frozen=True)
class Settings:
    """The config keys of a trajectory experiment beside the common ones."""

    trajectories: TrajectoryStudy = TrajectoryStudy()

    def datasets(self) -> tuple[str, ...]:
        """The measured datasets (`datasets.DATASETS`) the experiment reads: a run without them is skipped."""
        return ("trajectories",)


APE_STATISTICS = ("rmse", "mean", "median", "std", "min", "max", "sse")
"""evo's statistics of the APE, in its order (`metrics.StatisticsType`)."""

KIND = Kind(
    name="trajectory",
    settings=Settings,
    tables={
        "ape": (
            "pair",
            "mode",
            "estimator",
            "poses",
            *APE_STATISTICS,
            "scale",
            "rotation_deg",
            "translation_norm",
            "evo_rmse",
            "align_s",
        ),
        "paths": ("pair", "mode", "estimator", "trajectory", "pose", "x", "y", "z"),
    },
    order=100,
    package=__name__,
)
