"""What the rigidbench distribution ships, read from its own metadata (pyproject.toml, installed): the packages it
depends on, the extra that provides each optional one, and the estimators it bundles. One source for each list:
the provenance records these packages, a command missing one names its extra, configs say "bundled"."""

import re
from dataclasses import dataclass
from importlib import metadata

DISTRIBUTION = "rigidbench"
DEVELOPMENT_EXTRA = "dev"  # tools for working on the suite: they compute nothing a result depends on
# `name[extras] specifier; marker`, as importlib.metadata gives it; the marker names the extra that asks for it.
_REQUIREMENT = re.compile(
    r"\s*(?P<name>[A-Za-z0-9][A-Za-z0-9._-]*)\s*(?:\[(?P<extras>[^\]]*)\])?[^;]*"
    r"(?:;.*extra\s*==\s*['\"](?P<extra>[^'\"]+))?"
)


@dataclass(frozen=True)
class Requirement:
    name: str  # the distribution, normalised (`numpy`, `open3d-cpu`)
    extras: tuple[str, ...]  # the requirement's own extras (`dask[distributed]`)
    extra: str | None  # the extra of rigidbench that asks for it; None for a core dependency


def normalised(name: str) -> str:
    """A distribution's name as the packaging standards compare names (PEP 503)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def requirements() -> list[Requirement]:
    """rigidbench's declared requirements, in pyproject.toml's order; none when it is not installed (run from a
    bare checkout)."""
    try:
        declared = metadata.requires(DISTRIBUTION) or []
    except metadata.PackageNotFoundError:
        return []
    found = []
    for line in declared:
        parsed = _REQUIREMENT.match(line)
        if parsed is None:
            continue
        name, extras, extra = parsed.groups()
        own = tuple(normalised(e.strip()) for e in (extras or "").split(",") if e.strip())
        found.append(Requirement(normalised(name), own, extra))
    return [r for r in found if r.name != DISTRIBUTION]  # an extra that gathers others (`all`) adds no package


def recorded_packages() -> tuple[str, ...]:
    """The packages whose versions a result's provenance records: rigidbench and everything it can run with,
    core and optional, development tools left out."""
    names = [r.name for r in requirements() if r.extra != DEVELOPMENT_EXTRA]
    return (DISTRIBUTION, *dict.fromkeys(names))


def extra_providing(module: str) -> str | None:
    """The extra whose install provides the top-level `module` (an import name: `open3d`, `kiss_icp`,
    `distributed`), or None when no extra does. An import name matches a distribution of that name, a build of it
    (`open3d` is provided by `open3d-cpu`), or an extra of a requirement (`dask[distributed]`); the first extra in
    pyproject.toml's order that asks for it is named."""
    wanted = normalised(module)
    for requirement in requirements():
        name = requirement.name
        if requirement.extra is not None and (
            name == wanted or name.startswith(f"{wanted}-") or wanted in requirement.extras
        ):
            return requirement.extra
    return None


def bundled_estimators() -> list[str]:
    """What `estimators = "bundled"` means in a config: the built-ins (sorted), then the peers this distribution
    registers through its own entry points (sorted), whether or not their libraries are installed and whatever
    other plugins are."""
    from rigidbench.estimators.registry import ENTRY_POINT_GROUP, builtin_names

    try:
        points = metadata.distribution(DISTRIBUTION).entry_points.select(group=ENTRY_POINT_GROUP)
    except metadata.PackageNotFoundError:
        points = ()
    return [*builtin_names(), *sorted(point.name for point in points)]
