"""Config validation: every rejection names the file, the key and what was expected."""

import math
import re
from pathlib import Path

import pytest

from rigidbench.experiments.config import CONFIG_DIR, ConfigError, Tolerance, all_configs, load
from rigidbench.experiments.kinds import KINDS

TABLE3 = (CONFIG_DIR / "table3.toml").read_text()


def _estimators(text: str, value: str) -> str:
    """The config text with its estimators line set to `value`."""
    return re.sub(r"(?m)^estimators = .*$", f"estimators = {value}", text)


def _write(tmp_path: Path, text: str, name: str = "table3") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_shipped_configs_load():
    names = [e.name for e in all_configs()]
    assert {"table3", "fig4"} <= set(names)


def test_a_kind_without_a_figure_refuses_one(tmp_path):
    text = (CONFIG_DIR / "table3_readings.toml").read_text()
    text = text.replace("sizes = [5, 10, 20, 30]", 'sizes = [5, 10, 20, 30]\nfigure = "a.svg"')
    with pytest.raises(ConfigError) as error:
        load(_write(tmp_path, text, name="table3_readings"))
    assert "figure" in str(error.value) and "a readings experiment draws none" in str(error.value)


def test_defaults_come_from_code(tmp_path):
    minimal = """
name = "table3"
kind = "monte-carlo"
description = "minimal"
sizes = [5]
[outputs.sd]
file = "a.csv"
identifiers = ["estimator"]
[outputs.agreement]
file = "b.csv"
identifiers = ["estimator"]
[outputs.limits]
file = "c.csv"
identifiers = ["method"]
[outputs.seeds]
file = "d.csv"
identifiers = ["n_points"]
"""
    experiment = load(_write(tmp_path, minimal))
    settings = experiment.settings
    assert settings.noise.sigma == 0.5 and settings.motion.angle_deg == 36.0 and settings.trials.point_sets == 25


@pytest.mark.parametrize(
    ("edit", "key", "expected"),
    [
        (lambda t: "surprise = 1\n" + t, "surprise", "is not a known key; known keys here: aggregation"),
        (lambda t: t.replace("sigma = 0.5", "sigma = 0.5\nsigmaa = 1"), "noise.sigmaa", "known keys here: kind, sigma"),
        (lambda t: t.replace("sigma = 0.5", 'sigma = "half"'), "noise.sigma", "a finite number"),
        (lambda t: t.replace("sigma = 0.5", "sigma = -0.5"), "noise.sigma", "a noise level >= 0"),
        (lambda t: t.replace("point_sets = 25", "point_sets = 2.5"), "trials.point_sets", "an integer"),
        (lambda t: t.replace("noise_draws = 20", "noise_draws = 1"), "trials.noise_draws", "at least 2"),
        (lambda t: t.replace("sizes = [5, 10, 20, 30]", "sizes = [5, 40]"), "sizes", "at most 32 points"),
        (lambda t: t.replace("sizes = [5, 10, 20, 30]", "sizes = []"), "sizes", "non-empty"),
        (
            lambda t: t.replace('kind = "monte-carlo"', 'kind = "magic"'),
            "kind",
            "one of 'monte-carlo', 'readings', 'geometry",
        ),
        (lambda t: t.replace('model = "feeder"', 'model = "teapot"'), "scene.model", "one of 'feeder'"),
        (lambda t: t.replace("axis = [3.0, 4.0, 6.0]", "axis = [3.0, 4.0]"), "motion.axis", "a list of 3"),
        (lambda t: t.replace("axis = [3.0, 4.0, 6.0]", "axis = [0, 0, 0]"), "motion.axis", "non-zero"),
        (lambda t: t.replace('name = "table3"', 'name = "other"'), "name", "the file's own name"),
        (lambda t: t.replace("schema_version = 1", "schema_version = 2"), "schema_version", "schema version 1"),
        (lambda t: _estimators(t, "3"), "estimators", "a list of a string"),
        (lambda t: t.replace("[outputs.agreement]", "[outputs.extra]"), "outputs", "[outputs.sd], [outputs.agreement]"),
        (lambda t: t.replace('file = "table3.csv"', 'file = "table3.txt"'), "outputs.sd.file", "ending in .csv"),
        (
            lambda t: t.replace("default_tolerance = { absolute = 1e-12", "default_tolerance = { absolute = -1"),
            "outputs.sd.default_tolerance.absolute",
            "non-negative",
        ),
        (lambda t: t.replace("pooled = true", "pooled = 1"), "aggregation.pooled", "true or false"),
        # Non-finite numbers: TOML has nan and inf, and no setting means either.
        (lambda t: t.replace("sigma = 0.5", "sigma = nan"), "noise.sigma", "a finite number"),
        (
            lambda t: t.replace("translation = [7.0, 8.0, 13.0]", "translation = [7, inf, 13]"),
            "motion.translation[1]",
            "a finite number",
        ),
        (
            lambda t: t.replace("{ absolute = 1e-12, relative = 1e-9 }", "{ absolute = nan, relative = 1e-9 }"),
            "outputs.sd.default_tolerance.absolute",
            "a finite number",
        ),
        (
            lambda t: t.replace("{ at_most = 1e-8 }", "{ at_most = inf }", 1),
            "outputs.agreement.tolerance.max_translation_difference.at_most",
            "a finite number",
        ),
        # Estimator lists.
        (lambda t: _estimators(t, "[]"), "estimators", "at least one estimator"),
        (
            lambda t: _estimators(t, '["dq", "arun-svd", "dq"]'),
            "estimators",
            "listed more than once: dq",
        ),
        # Files stay inside --out, one table per file.
        (lambda t: t.replace('file = "table3.csv"', 'file = "../../x.csv"'), "outputs.sd.file", "no folder"),
        (lambda t: t.replace('file = "table3.csv"', 'file = "/tmp/x.csv"'), "outputs.sd.file", "no folder"),
        (lambda t: t.replace('file = "table3.csv"', 'file = ".csv"'), "outputs.sd.file", "plain file name"),
        (
            lambda t: t.replace('file = "table3_agreement.csv"', 'file = "table3.csv"'),
            "outputs",
            "table3.csv is named twice",
        ),
        (
            lambda t: t.replace('figure = "table3.svg"', 'figure = "table3.png"'),
            "figure",
            "a plain .svg file name",
        ),
        # Columns that the table does not have.
        (
            lambda t: t.replace('identifiers = ["estimator", "n_points"]', 'identifiers = ["estimator", "n"]', 1),
            "outputs.sd",
            "no such column: n",
        ),
        (
            lambda t: t.replace("tolerance.max_rotation_difference_deg", "tolerance.max_rotation_deg"),
            "outputs.agreement",
            "no such column: max_rotation_deg",
        ),
        (
            lambda t: t.replace(
                'identifiers = ["estimator", "n_points"]', 'identifiers = ["estimator", "estimator"]', 1
            ),
            "outputs.sd.identifiers",
            "listed more than once: estimator",
        ),
        (
            lambda t: t.replace("{ at_most = 1e-8 }", "{ at_most = 1e-8, relative = 1e-3 }", 1),
            "outputs.agreement.tolerance.max_translation_difference.at_most",
            "a bound alone",
        ),
    ],
)
def test_rejections_name_file_key_and_expectation(tmp_path, edit, key, expected):
    path = _write(tmp_path, edit(TABLE3))
    with pytest.raises(ConfigError) as raised:
        load(path)
    message = str(raised.value)
    assert str(path) in message and f"[{key}]" in message and expected in message, message


def test_invalid_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="valid TOML"):
        load(_write(tmp_path, "name = "))
    with pytest.raises(ConfigError) as raised:
        load(tmp_path / "absent.toml")
    # About the file, not a key: no key path in brackets.
    assert str(raised.value) == f"{tmp_path / 'absent.toml'}: expected an existing config file"


def test_the_name_defaults_to_the_file_stem(tmp_path):
    experiment = load(_write(tmp_path, TABLE3.replace('name = "table3"\n', ""), name="table3"))
    assert experiment.name == "table3"
    assert experiment.digest == load(CONFIG_DIR / "table3.toml").digest  # as if it were written


ICP_BUNNY = (CONFIG_DIR / "icp_bunny.toml").read_text()


@pytest.mark.parametrize(
    ("text", "key", "suggested"),
    [
        (TABLE3.replace('kind = "monte-carlo"', 'kind = "monte-carl"'), "kind", "monte-carlo"),
        (TABLE3.replace("[trials]", "[trails]"), "trails", "trials"),
        (TABLE3.replace("sigma = 0.5", "sigmaa = 0.5"), "noise.sigmaa", "sigma"),
        (TABLE3.replace('model = "feeder"', 'model = "feedr"'), "scene.model", "feeder"),
        (ICP_BUNNY.replace('"kdtree+normals"', '"kdtree+normal"'), "registration.frontends[1]", "kdtree+normals"),
        (ICP_BUNNY.replace('"kiss-icp-own"', '"kiss-icp-owns"'), "registration.frontends[4]", "kiss-icp-own"),
        (ICP_BUNNY.replace("max_iterations =", "max_iteration ="), "registration.max_iteration", "max_iterations"),
    ],
)
def test_a_misspelt_name_gets_the_closest_known_one(tmp_path, text, key, suggested):
    name = "icp_bunny" if "registration" in text else "table3"
    with pytest.raises(ConfigError) as raised:
        load(_write(tmp_path, text, name=name))
    message = str(raised.value)
    assert f"[{key}]" in message and f"(did you mean {suggested!r}?)" in message, message


def test_no_suggestion_for_a_name_like_none_of_the_known_ones(tmp_path):
    with pytest.raises(ConfigError) as raised:
        load(_write(tmp_path, TABLE3.replace('kind = "monte-carlo"', 'kind = "zzz"')))
    assert "did you mean" not in str(raised.value)


def test_kiss_icp_own_says_to_list_the_front_end_instead(tmp_path):
    text = ICP_BUNNY.replace('"kiss-icp-own"]', "]").replace(
        "[registration]\n", "[registration]\nkiss_icp_own = true\n"
    )
    with pytest.raises(ConfigError) as raised:
        load(_write(tmp_path, text, name="icp_bunny"))
    message = str(raised.value)
    assert "[registration.kiss_icp_own]" in message and "list 'kiss-icp-own' in [registration] frontends" in message


@pytest.mark.parametrize("frontends", ["[]", '["kdtree", "kdtree"]'])
def test_a_registration_lists_each_front_end_once(tmp_path, frontends):
    text = re.sub(r"(?m)^frontends = .*$", f"frontends = {frontends}", ICP_BUNNY)
    with pytest.raises(ConfigError, match=r"\[registration.frontends\] expected at least one front-end, each once"):
        load(_write(tmp_path, text, name="icp_bunny"))


def test_a_scan_dataset_reads_no_motion_or_noise(tmp_path):
    bunny = load(CONFIG_DIR / "icp_bunny.toml")
    assert bunny.settings.motion is None and "motion" not in bunny.as_dict() and "noise" not in bunny.as_dict()
    with pytest.raises(ConfigError, match=r"\[motion\] expected no \[motion\] section: only the synthetic dataset"):
        load(_write(tmp_path, ICP_BUNNY + "\n[motion]\nangle_deg = 10.0\n", name="icp_bunny"))
    synthetic = load(CONFIG_DIR / "icp_synthetic.toml")
    assert synthetic.settings.motion.angle_deg == 36.0 and synthetic.as_dict()["noise"]["sigma"] == 0.5


def test_unknown_estimator_is_a_config_error(tmp_path):
    from rigidbench.experiments.runner import estimator_names

    experiment = load(_write(tmp_path, _estimators(TABLE3, '["dq", "nope"]')))
    with pytest.raises(ConfigError, match=r"\[estimators\] expected registered names: arun-svd.*got \['nope'\]"):
        estimator_names(experiment)


BUNDLED = [
    "arun-svd",
    "dq",
    "faugeras-hebert",
    "horn-orthonormal",
    "horn-quaternion",
    "evo-umeyama",
    "open3d-umeyama",
    "scipy-kabsch",
]


def test_bundled_lists_the_estimators_the_committed_configs_listed_by_name(tmp_path):
    saying_bundled = [p for p in sorted(CONFIG_DIR.glob("*.toml")) if 'estimators = "bundled"' in p.read_text()]
    assert len(saying_bundled) >= 9
    for path in saying_bundled:
        experiment = load(path)
        assert experiment.estimators == BUNDLED, path
        # The effective config, and so its hash and the committed provenance, are those of the explicit list.
        explicit = load(_write(tmp_path, _estimators(path.read_text(), repr(BUNDLED).replace("'", '"')), path.stem))
        assert explicit.as_dict() == experiment.as_dict() and explicit.digest == experiment.digest


def test_bundled_does_not_depend_on_the_plugins_installed(tmp_path, monkeypatch):
    from rigidbench.estimators.registry import REGISTRY

    # A peer whose library is missing is still bundled: the committed configs must not change with the machine.
    monkeypatch.setitem(REGISTRY.unavailable, "evo-umeyama", "evo is not installed")
    monkeypatch.delitem(REGISTRY._estimators, "evo-umeyama", raising=False)
    assert load(_write(tmp_path, _estimators(TABLE3, '"bundled"'))).estimators == BUNDLED


@pytest.mark.parametrize("value", ['"bundeld"', '"every"', '""'])
def test_an_unknown_estimators_word_is_a_config_error(tmp_path, value):
    path = _write(tmp_path, _estimators(TABLE3, value))
    with pytest.raises(ConfigError) as raised:
        load(path)
    message = str(raised.value)
    assert str(path) in message and "[estimators]" in message and '"all" or "bundled"' in message, message


def test_digest_changes_with_the_config(tmp_path):
    a = load(_write(tmp_path, TABLE3))
    b = load(_write(tmp_path, TABLE3.replace("seed = 1991", "seed = 1992")))
    assert a.digest != b.digest and len(a.digest) == 64


def test_a_figure_outside_the_results_folder_is_refused(tmp_path):
    fig4 = (CONFIG_DIR / "fig4.toml").read_text()
    path = _write(tmp_path, fig4.replace('figure = "fig4.svg"', 'figure = "../../x.svg"'), "fig4")
    with pytest.raises(ConfigError, match=r"\[figure\] expected a plain .svg file name"):
        load(path)


def test_regime_tolerances_need_the_regime_column(tmp_path):
    text = (CONFIG_DIR / "degenerate.toml").read_text().replace('regime_column = "regime"\n', "")
    with pytest.raises(ConfigError, match=r"\[outputs.outcomes.regime_column\]"):
        load(_write(tmp_path, text, "degenerate"))


def test_overrides_are_validated_like_the_file(tmp_path):
    path = _write(tmp_path, TABLE3)
    trials = load(path, overrides={"trials": {"point_sets": 3}}).settings.trials
    assert (trials.point_sets, trials.noise_draws) == (3, 20)
    with pytest.raises(ConfigError, match=r"\[trials.point_sets\] expected at least 1 point set"):
        load(path, overrides={"trials": {"point_sets": 0}})


def test_every_shipped_config_names_only_columns_its_tables_have():
    for experiment in all_configs():
        for role, output in experiment.outputs.items():
            assert output.columns_named() <= set(KINDS[experiment.kind].tables[role]), (experiment.name, role)


def test_a_config_carries_only_its_kinds_settings(tmp_path):
    # table3's hash does not move when another kind's defaults do: it holds no ICP or noise-sweep settings.
    table3 = load(CONFIG_DIR / "table3.toml")
    assert "registration" not in table3.as_dict() and "noise_study" not in table3.as_dict()
    with pytest.raises(ConfigError, match=r"\[registration\] is not a known key"):
        load(_write(tmp_path, TABLE3 + "\n[registration]\nmax_iterations = 3\n"))


def test_a_missing_or_empty_config_folder_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match="a folder holding experiment configs"):
        all_configs(tmp_path / "typo")
    with pytest.raises(ConfigError, match="a folder holding experiment configs"):
        all_configs(tmp_path)


@pytest.mark.parametrize(
    ("expected", "actual", "accepted"),
    [
        (math.inf, math.inf, True),
        (-math.inf, -math.inf, True),
        (math.inf, -math.inf, False),
        (math.inf, 1e308, False),
        (1.0, math.inf, False),
        (math.nan, math.nan, True),
        (math.nan, math.inf, False),
        (1.0, 1.0 + 1e-13, True),
    ],
)
def test_a_tolerance_matches_an_infinity_only_with_itself(expected, actual, accepted):
    tolerance = Tolerance(absolute=1e-12, relative=1e-9)
    assert tolerance.accepts(expected, actual) is accepted
    assert Tolerance(relative=1.0, loose=True).accepts(expected, actual) is accepted
