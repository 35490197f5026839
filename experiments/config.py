"""Typed, validated experiment configs: defaults live in these dataclasses, TOML files override them.

`load(path)` rejects unknown keys, wrong types and impossible values with a `ConfigError` that names the
file, the key and what was expected. The effective config (defaults filled in) is saved with every result,
and its hash identifies the result's provenance.
"""

import dataclasses
import hashlib
import json
import math
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

SCHEMA_VERSION = 1

_REGISTRATION_RUN = ("pair", "frontend", "estimator")
TABLES: dict[str, dict[str, tuple[str, ...]]] = {
    "monte-carlo": {
        "sd": ("estimator", "n_points", "sd_x", "sd_y", "sd_z", "sd_theta_deg", "pooled_sd_x", "pooled_sd_y",
               "pooled_sd_z", "pooled_sd_theta_deg"),
        "agreement": ("estimator", "n_points", "reference", "max_translation_difference",
                      "max_rotation_difference_deg"),
    },
    "timing": {
        "timing": ("estimator", "n_samples", "n_points", "n_directions", "median_s", "per_problem_batched_s",
                   "batch_size", "repeats"),
    },
    "noise-sweep": {
        "errors": ("scene", "noise_kind", "n_points", "noise", "estimator", "trials", "failed", "median_rotation_deg",
                   "p95_rotation_deg", "median_translation", "p95_translation"),
        "paired": ("scene", "noise_kind", "n_points", "noise", "estimator", "reference", "trials", "same_to_rounding",
                   "median_rotation_difference_deg", "ci_low_deg", "ci_high_deg", "differs", "equivalent",
                   "max_estimate_difference_deg"),
    },
    "degenerate": {
        "outcomes": ("case", "closeness", "noise", "estimator", "mode", "regime", "trials", "correct", "optimal",
                     "reflection", "wrong", "DegenerateInputError", "other error", "median_rotation_deg",
                     "max_rotation_deg", "median_rms", "other_errors"),
    },
    "mixed": {
        "errors": ("n_points", "n_directions", "direction_weight", "estimator", "features", "trials", "failed",
                   "median_rotation_deg", "p95_rotation_deg", "median_translation", "p95_translation"),
        "paired": ("n_points", "n_directions", "direction_weight", "comparison", "metric", "estimator", "other",
                   "trials", "median_difference", "ci_low", "ci_high", "differs", "median", "other_median"),
    },
    "registration": {
        "runs": (*_REGISTRATION_RUN, "status", "converged", "iterations", "rotation_error_deg", "translation_error",
                 "success", "ignored", "wall_s"),
        "history": (*_REGISTRATION_RUN, "iteration", "pairs", "rotation_error_deg", "translation_error"),
    },
}  # fmt: skip
"""The tables each kind of experiment writes (by role) and their columns; a config names their files, their
identifier columns and their tolerances, and may name no column that is not here."""

KINDS_WITH_FIGURES = ("timing", "noise-sweep", "degenerate", "mixed", "registration")
"""The kinds that draw a figure (`figures.FIGURES`); a config of another kind may not name one."""


def plain_file_name(name: str, suffix: str) -> bool:
    """True for a visible file name with `suffix` and no folder part, so that it stays inside the results folder."""
    return (
        name.endswith(suffix)
        and len(name) > len(suffix)
        and Path(name).name == name
        and not name.startswith(".")
        and "\\" not in name
        and "/" not in name
    )


class ConfigError(ValueError):
    """A config file is malformed; the message names the file, the key and what was expected."""

    def __init__(self, file: Path | str, key: str, expected: str, got: Any = dataclasses.MISSING):
        got_text = "" if got is dataclasses.MISSING else f", got {got!r}"
        super().__init__(f"{file}: [{key}] expected {expected}{got_text}")

    @classmethod
    def unknown_key(cls, file: Path | str, key: str, known: list[str]) -> "ConfigError":
        error = cls(file, key, "")
        error.args = (f"{file}: [{key}] is not a known key; known keys here: {', '.join(known)}",)
        return error


@dataclass(frozen=True)
class Scene:
    model: Literal["feeder"] = "feeder"
    features: Literal["points", "directions", "both"] = "points"
    # Where points come from: the model's vertices (the paper's protocol) or its surface.
    points_from: Literal["vertices", "surface"] = "vertices"


@dataclass(frozen=True)
class Motion:
    axis: tuple[float, float, float] = (3.0, 4.0, 6.0)
    angle_deg: float = 36.0
    translation: tuple[float, float, float] = (7.0, 8.0, 13.0)

    def problems(self) -> list[tuple[str, str]]:
        if all(a == 0 for a in self.axis):
            return [("axis", "a non-zero rotation axis")]
        return []


@dataclass(frozen=True)
class Noise:
    kind: Literal["gaussian"] = "gaussian"
    sigma: float = 0.5  # standard deviation of each measured coordinate

    def problems(self) -> list[tuple[str, str]]:
        return [("sigma", "a noise level >= 0")] if self.sigma < 0 else []


@dataclass(frozen=True)
class Trials:
    point_sets: int = 25
    noise_draws: int = 20

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if self.point_sets < 1:
            out.append(("point_sets", "at least 1 point set"))
        if self.noise_draws < 2:
            out.append(("noise_draws", "at least 2 noise draws (a standard deviation needs two)"))
        return out


@dataclass(frozen=True)
class Aggregation:
    # The standard deviation over the noise draws of one point set, then the mean over the point sets.
    method: Literal["mean-of-set-sd"] = "mean-of-set-sd"
    ddof: int = 1  # sample standard deviation
    pooled: bool = True  # also the standard deviation over all trials, as extra columns

    def problems(self) -> list[tuple[str, str]]:
        return [("ddof", "0 or 1")] if self.ddof not in (0, 1) else []


@dataclass(frozen=True)
class Timing:
    repeats: int = 25  # single calls timed per size; the median is reported
    large_repeats: int = 5  # repeats for sizes of at least `large_from` samples
    large_from: int = 100_000
    batch_elements: int = 300_000  # samples per batched call: batch size = min(max_batch, this // n)
    max_batch: int = 1000

    def problems(self) -> list[tuple[str, str]]:
        return [(k, "a positive integer") for k, v in dataclasses.asdict(self).items() if v < 1]


@dataclass(frozen=True)
class NoiseStudy:
    """Isotropic and anisotropic Gaussian noise, as a fraction of the object's size, over scenes and sizes."""

    levels: list[float] = field(default_factory=lambda: [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-3, 1e-2, 3e-2, 1e-1])
    scenes: list[Literal["random-box", "feeder"]] = field(default_factory=lambda: ["random-box", "feeder"])
    noise_kinds: list[Literal["isotropic", "anisotropic"]] = field(default_factory=lambda: ["isotropic", "anisotropic"])
    anisotropy: tuple[float, float, float] = (0.5, 1.0, 3.0)  # per-axis multipliers of sigma (measured frame)
    trials: int = 200  # problems per cell, fewer for large N (points_budget)
    points_budget: int = 400_000  # trials x N at most this per cell
    reference: str = "arun-svd"  # the estimator the paired comparisons are against
    confidence: float = 0.95
    # Two estimators are equivalent in a cell when the whole confidence interval of their paired difference
    # lies within this fraction of the reference's median error.
    equivalence_margin: float = 1e-3

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if not self.levels or any(v < 0 for v in self.levels):
            out.append(("levels", "a non-empty list of noise levels >= 0"))
        if min(self.anisotropy) <= 0:
            out.append(("anisotropy", "positive multipliers"))
        if self.trials < 2:
            out.append(("trials", "at least 2 trials (paired statistics need two)"))
        if not 0 < self.confidence < 1:
            out.append(("confidence", "a confidence level between 0 and 1"))
        return out


@dataclass(frozen=True)
class DegenerateStudy:
    """Point sets at and near the degenerate limits, with and without noise (noise as a fraction of size)."""

    cases: list[
        Literal["planar", "collinear", "nearly-collinear", "nearly-coincident", "cloudcompare-236", "cloudcompare-498"]
    ] = field(default_factory=lambda: ["planar", "collinear", "nearly-collinear", "nearly-coincident",
                                       "cloudcompare-236", "cloudcompare-498"])  # fmt: skip
    closeness: list[float] = field(default_factory=lambda: [1e-1, 1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12])
    noise_levels: list[float] = field(default_factory=lambda: [0.0, 1e-3])
    n_points: int = 10
    trials: int = 50
    correct_rotation_deg: float = 1e-4  # noise-free: correct when the rotation error is below this
    optimal_cost_rtol: float = 1e-6  # noisy: correct when the cost is this close to the best estimator's

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if any(not 0 < c < 1 for c in self.closeness):
            out.append(("closeness", "distances to the degenerate limit between 0 and 1"))
        if self.n_points < 4:
            out.append(("n_points", "at least 4 points"))
        if any(v < 0 for v in self.noise_levels):
            out.append(("noise_levels", "noise levels >= 0"))
        return out


@dataclass(frozen=True)
class MixedStudy:
    """Feeder vertices plus unit directions (face normals and edge directions), with direction noise."""

    direction_counts: list[int] = field(default_factory=lambda: [3, 6, 12])
    direction_sigma: float = 0.005  # per component of a unit direction, before renormalising
    direction_weights: list[float] = field(default_factory=lambda: [0.01, 0.1, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5])
    trials: int = 200
    confidence: float = 0.95

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if any(m < 1 for m in self.direction_counts):
            out.append(("direction_counts", "positive direction counts"))
        if self.direction_sigma < 0:
            out.append(("direction_sigma", "a noise level >= 0"))
        if any(w <= 0 for w in self.direction_weights):
            out.append(("direction_weights", "positive weights"))
        if self.trials < 2:
            out.append(("trials", "at least 2 trials"))
        return out

    @staticmethod
    def likelihood_weight(point_sigma: float, direction_sigma: float) -> float:
        """a / b = sigma_p^2 / sigma_d^2: the weight that makes E the negative log-likelihood."""
        return point_sigma**2 / direction_sigma**2


@dataclass(frozen=True)
class RegistrationStudy:
    """Every estimator inside every ICP front-end on scan pairs, from a perturbed or a global start."""

    dataset: Literal["stanford-bunny", "small-gicp", "3dmatch-demo", "synthetic"] = "synthetic"
    pairs: list[str] = field(default_factory=list)  # bunny pairs as "target<-source"
    frontends: list[Literal["kdtree", "kdtree+normals", "open3d", "open3d+global", "kiss-icp"]] = field(
        default_factory=lambda: ["kdtree", "kdtree+normals", "open3d", "kiss-icp"]
    )
    kiss_icp_own: bool = True  # also kiss-icp's own registration, as a peer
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
        if any("<-" not in pair for pair in self.pairs):
            out.append(("pairs", "pairs written 'target<-source'"))
        if self.max_iterations < 1 or self.success_rotation_deg <= 0 or self.success_translation <= 0:
            out.append(("max_iterations", "positive iteration counts and success thresholds"))
        return out


@dataclass(frozen=True)
class Tolerance:
    """How far a regenerated numeric cell may drift: |a - e| <= absolute + relative |e| by default.

    Every column is of one of three classes, and each config says beside its tolerances which and why: exact
    (both zero: identifiers, counts no rounding can change), statistical (Monte Carlo quantities, stable to
    rounding: tight tolerances) and rounding-level (errors at the eps scale, agreement between estimators,
    answers on data that do not determine them). A rounding-level column is compared as an order of magnitude
    (`decades`: |log10(a / e)| at most this, or |a - e| <= absolute) or against a bound (`at_most`: both the
    committed and the regenerated value at most this), never value to value.
    """

    absolute: float = 0.0
    relative: float = 0.0
    # A loose column (wall-clock timings) is reported when it drifts but never fails the diff.
    loose: bool = False
    decades: float | None = None
    at_most: float | None = None

    def problems(self) -> list[tuple[str, str]]:
        if self.absolute < 0 or self.relative < 0:
            return [("absolute", "non-negative tolerances")]
        if self.decades is not None and (self.decades <= 0 or self.relative or self.at_most is not None):
            return [("decades", "a positive number of decades, with at most an absolute floor beside it")]
        if self.at_most is not None and (self.absolute or self.relative or self.loose):
            return [("at_most", "a bound alone: a rounding-level column is not also compared value to value")]
        return []

    def accepts(self, expected: float, actual: float) -> bool:
        if math.isnan(expected) or math.isnan(actual):
            return math.isnan(expected) and math.isnan(actual)
        if self.at_most is not None:
            return expected <= self.at_most and actual <= self.at_most
        if abs(actual - expected) <= self.absolute + self.relative * abs(expected):
            return True
        return (
            self.decades is not None
            and expected > 0
            and actual > 0
            and abs(math.log10(actual / expected)) <= self.decades
        )

    def describe(self) -> str:
        if self.at_most is not None:
            return f"at most {self.at_most:g}"
        if self.decades is not None:
            return f"{self.decades:g} decade(s) or abs {self.absolute:g}"
        return f"abs {self.absolute:g} + rel {self.relative:g}"


@dataclass(frozen=True)
class Output:
    """One result table: its file name in the results folder, its key columns and per-column tolerances.

    Where a table's rows differ in class (noise-free rows carry rounding-level errors where noisy rows carry
    statistical ones), the table names the column that says each row's regime (`regime_column`), and
    `regime_tolerance[regime][column]` overrides the column's tolerance in the rows of that regime.
    """

    file: str
    identifiers: list[str]
    tolerance: dict[str, Tolerance] = field(default_factory=dict)
    default_tolerance: Tolerance = Tolerance(absolute=1e-12, relative=1e-9)
    regime_column: str = ""
    regime_tolerance: dict[str, dict[str, Tolerance]] = field(default_factory=dict)

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if not plain_file_name(self.file, ".csv"):
            out.append(("file", "a plain file name ending in .csv (no folder, not hidden): it is written inside --out"))
        if not self.identifiers:
            out.append(("identifiers", "at least one identifier column"))
        elif duplicated := sorted({c for c in self.identifiers if self.identifiers.count(c) > 1}):
            out.append(("identifiers", f"each column once; listed more than once: {', '.join(duplicated)}"))
        if self.regime_tolerance and not self.regime_column:
            out.append(("regime_column", "the column that names each row's regime, for [regime_tolerance]"))
        return out

    def tolerance_of(self, column: str, regime: str | None = None) -> Tolerance:
        if regime is not None and column in self.regime_tolerance.get(regime, {}):
            return self.regime_tolerance[regime][column]
        return self.tolerance.get(column, self.default_tolerance)

    def columns_named(self) -> set[str]:
        """Every column this output's settings refer to: they must exist in the table its kind writes."""
        named = {*self.identifiers, *self.tolerance, *(c for t in self.regime_tolerance.values() for c in t)}
        return named | ({self.regime_column} if self.regime_column else set())


@dataclass(frozen=True)
class Experiment:
    name: str
    kind: Literal["monte-carlo", "timing", "noise-sweep", "degenerate", "mixed", "registration"]
    description: str
    outputs: dict[str, Output]  # keyed by the table's role in its kind (TABLES)
    schema_version: int = SCHEMA_VERSION
    seed: int = 0
    estimators: list[str] | Literal["all"] = "all"
    scene: Scene = Scene()
    motion: Motion = Motion()
    noise: Noise = Noise()
    sizes: list[int] = field(default_factory=list)  # points per problem (monte-carlo) or samples (timing)
    trials: Trials = Trials()
    aggregation: Aggregation = Aggregation()
    timing: Timing = Timing()
    noise_study: NoiseStudy = NoiseStudy()
    degenerate_study: DegenerateStudy = DegenerateStudy()
    mixed_study: MixedStudy = MixedStudy()
    registration: RegistrationStudy = RegistrationStudy()
    figure: str = ""  # file name of the figure in the results folder, if the experiment draws one

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if self.schema_version != SCHEMA_VERSION:
            out.append(("schema_version", f"schema version {SCHEMA_VERSION}"))
        if self.kind not in ("degenerate", "registration") and (not self.sizes or any(n < 1 for n in self.sizes)):
            out.append(("sizes", "a non-empty list of positive sizes"))
        if self.seed < 0:
            out.append(("seed", "a non-negative integer seed"))
        if self.figure and not plain_file_name(self.figure, ".svg"):
            out.append(("figure", "a plain .svg file name (no folder, not hidden): it is written inside --out"))
        if self.figure and self.kind not in KINDS_WITH_FIGURES:
            out.append(("figure", f"no figure: a {self.kind} experiment draws none (leave the key out)"))
        if isinstance(self.estimators, list):
            if not self.estimators:
                out.append(("estimators", 'at least one estimator name, or "all"'))
            elif duplicated := sorted({n for n in self.estimators if self.estimators.count(n) > 1}):
                out.append(("estimators", f"each estimator once; listed more than once: {', '.join(duplicated)}"))
        tables = TABLES[self.kind]
        if set(self.outputs) != set(tables):
            roles = ", ".join(f"[outputs.{r}]" for r in tables)
            out.append(("outputs", f"exactly the tables {roles} for a {self.kind} experiment"))
        for role, output in self.outputs.items():
            if unknown := sorted(output.columns_named() - set(tables.get(role, output.columns_named()))):
                out.append((f"outputs.{role}", f"columns of the {role} table ({', '.join(tables[role])}); "
                                               f"no such column: {', '.join(unknown)}"))  # fmt: skip
        files = [o.file for o in self.outputs.values()] + ([self.figure] if self.figure else [])
        if shared := sorted({f for f in files if files.count(f) > 1}):
            out.append(("outputs", f"one file per table and figure; {', '.join(shared)} is named twice"))
        from_vertices = self.kind in ("monte-carlo", "mixed") and self.scene.points_from == "vertices"
        if from_vertices and max(self.sizes, default=0) > 32:
            out.append(("sizes", "at most 32 points when drawing from the Feeder's 32 vertices"))
        if self.kind == "monte-carlo" and self.scene.features != "points":
            out.append(("scene", "features = 'points' (monte-carlo experiments use points only)"))
        return out

    def output(self, file: str) -> Output:
        return next(o for o in self.outputs.values() if o.file == file)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def digest(self) -> str:
        """sha256 of the effective config: equal digests mean equal experiments."""
        canonical = json.dumps(self.as_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()


def _describe(hint: Any) -> str:
    origin = typing.get_origin(hint)
    if origin is Literal:
        return "one of " + ", ".join(repr(c) for c in typing.get_args(hint))
    if origin in (list, tuple):
        args = typing.get_args(hint)
        count = f"{len(args)} " if origin is tuple and Ellipsis not in args else ""
        return f"a list of {count}{_describe(args[0])} values"
    if origin in (types.UnionType, typing.Union):
        return " or ".join(_describe(a) for a in typing.get_args(hint) if a is not type(None))
    if origin is dict:
        return "a table"
    if dataclasses.is_dataclass(hint):
        return "a table"
    return {bool: "true or false", int: "an integer", float: "a finite number", str: "a string"}.get(hint, str(hint))


def _coerce(hint: Any, value: Any, key: str, file: Path) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    fail = ConfigError(file, key, _describe(hint), value)
    if origin in (types.UnionType, typing.Union):
        for option in args:
            try:
                return _coerce(option, value, key, file)
            except ConfigError:
                continue
        raise fail
    if hint is type(None) and value is None:  # optional settings, as the provenance JSON stores them
        return None
    if origin is Literal:
        if value in args:
            return value
        raise fail
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise fail
        return build(hint, value, file, key)
    if origin is dict:
        if not isinstance(value, dict):
            raise fail
        return {k: _coerce(args[1], v, f"{key}.{k}", file) for k, v in value.items()}
    if origin in (list, tuple):
        if not isinstance(value, list):
            raise fail
        if origin is tuple and len(value) != len(args):
            raise fail
        item_hints = args if origin is tuple else [args[0]] * len(value)
        items = [_coerce(h, v, f"{key}[{i}]", file) for i, (h, v) in enumerate(zip(item_hints, value, strict=True))]
        return tuple(items) if origin is tuple else items
    if hint is float and isinstance(value, int | float) and not isinstance(value, bool):
        if not math.isfinite(value):  # TOML has nan and inf; no setting of an experiment means either
            raise ConfigError(file, key, "a finite number", value)
        return float(value)
    if hint is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if hint in (bool, str) and isinstance(value, hint):
        return value
    raise fail


def build(cls: type, data: dict[str, Any], file: Path | str, where: str = "") -> Any:
    """Construct dataclass `cls` from a TOML table, checking keys, types and each section's `problems()`."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    prefix = f"{where}." if where else ""
    for key in data:
        if key not in fields:
            raise ConfigError.unknown_key(file, prefix + key, sorted(fields))
    values = {}
    for name, spec in fields.items():
        if name in data:
            values[name] = _coerce(hints[name], data[name], prefix + name, file)
        elif spec.default is dataclasses.MISSING and spec.default_factory is dataclasses.MISSING:
            raise ConfigError(file, prefix + name, f"a value ({_describe(hints[name])}); the key is required")
    obj = cls(**values)
    for key, expected in getattr(obj, "problems", list)():
        raise ConfigError(file, prefix + key, expected, getattr(obj, key, dataclasses.MISSING))
    return obj


def load(path: Path | str, overrides: dict[str, Any] | None = None) -> Experiment:
    """Read and validate one experiment config file, with `overrides` (a nested table, as in the TOML) merged
    over it before validation: how tests and sweeps shrink a config without editing its text."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(path, "", "an existing config file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(path, "", f"a readable config file ({error})") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(path, "", f"valid TOML ({error})") from None
    experiment = build(Experiment, _merged(data, overrides or {}), path)
    if experiment.name != path.stem:
        raise ConfigError(path, "name", f"the file's own name {path.stem!r}", experiment.name)
    return experiment


def _merged(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    merged = dict(data)
    for key, value in overrides.items():
        both_tables = isinstance(value, dict) and isinstance(merged.get(key), dict)
        merged[key] = _merged(merged[key], value) if both_tables else value
    return merged


CONFIG_DIR = Path(__file__).parent / "configs"


def all_configs(directory: Path = CONFIG_DIR) -> list[Experiment]:
    """Every experiment config in `directory`, sorted by name; a missing or empty folder is a ConfigError."""
    directory = Path(directory)
    paths = sorted(directory.glob("*.toml")) if directory.is_dir() else []
    if not paths:
        raise ConfigError(directory, "", "a folder holding experiment configs (*.toml)")
    return [load(p) for p in paths]
