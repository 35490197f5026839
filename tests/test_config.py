"""Config validation: every rejection names the file, the key and what was expected."""

from pathlib import Path

import pytest

from experiments.config import CONFIG_DIR, ConfigError, all_configs, load

TABLE3 = (CONFIG_DIR / "table3.toml").read_text()


def _write(tmp_path: Path, text: str, name: str = "table3") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_shipped_configs_load():
    names = [e.name for e in all_configs()]
    assert {"table3", "fig4"} <= set(names)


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
"""
    experiment = load(_write(tmp_path, minimal))
    assert experiment.noise.sigma == 0.5 and experiment.motion.angle_deg == 36.0 and experiment.trials.point_sets == 25


@pytest.mark.parametrize(
    ("edit", "key", "expected"),
    [
        (lambda t: "surprise = 1\n" + t, "surprise", "is not a known key; known keys here: aggregation"),
        (lambda t: t.replace("sigma = 0.5", "sigma = 0.5\nsigmaa = 1"), "noise.sigmaa", "known keys here: kind, sigma"),
        (lambda t: t.replace("sigma = 0.5", 'sigma = "half"'), "noise.sigma", "a number"),
        (lambda t: t.replace("sigma = 0.5", "sigma = -0.5"), "noise.sigma", "a noise level >= 0"),
        (lambda t: t.replace("point_sets = 25", "point_sets = 2.5"), "trials.point_sets", "an integer"),
        (lambda t: t.replace("noise_draws = 20", "noise_draws = 1"), "trials.noise_draws", "at least 2"),
        (lambda t: t.replace("sizes = [5, 10, 20, 30]", "sizes = [5, 40]"), "sizes", "at most 32 points"),
        (lambda t: t.replace("sizes = [5, 10, 20, 30]", "sizes = []"), "sizes", "non-empty"),
        (lambda t: t.replace('kind = "monte-carlo"', 'kind = "magic"'), "kind", "one of 'monte-carlo', 'timing'"),
        (lambda t: t.replace('model = "feeder"', 'model = "teapot"'), "scene.model", "one of 'feeder'"),
        (lambda t: t.replace("axis = [3.0, 4.0, 6.0]", "axis = [3.0, 4.0]"), "motion.axis", "a list of 3"),
        (lambda t: t.replace("axis = [3.0, 4.0, 6.0]", "axis = [0, 0, 0]"), "motion.axis", "non-zero"),
        (lambda t: t.replace('name = "table3"', 'name = "other"'), "name", "the file's own name"),
        (lambda t: t.replace('name = "table3"\n', ""), "name", "the key is required"),
        (lambda t: t.replace("schema_version = 1", "schema_version = 2"), "schema_version", "schema version 1"),
        (lambda t: t.replace('estimators = "all"', "estimators = 3"), "estimators", "a list of a string"),
        (lambda t: t.replace("[outputs.agreement]", "[outputs.extra]"), "outputs", "[outputs.sd], [outputs.agreement]"),
        (lambda t: t.replace('file = "table3.csv"', 'file = "table3.txt"'), "outputs.sd.file", "ending in .csv"),
        (
            lambda t: t.replace("default_tolerance = { absolute = 1e-12", "default_tolerance = { absolute = -1"),
            "outputs.sd.default_tolerance.absolute",
            "non-negative",
        ),
        (lambda t: t.replace("pooled = true", "pooled = 1"), "aggregation.pooled", "true or false"),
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
    with pytest.raises(ConfigError, match="an existing config file"):
        load(tmp_path / "absent.toml")


def test_unknown_estimator_is_a_config_error(tmp_path):
    from experiments.runner import estimator_names

    experiment = load(_write(tmp_path, TABLE3.replace('estimators = "all"', 'estimators = ["dq", "nope"]')))
    with pytest.raises(ConfigError, match=r"\[estimators\] expected registered names: arun-svd.*got \['nope'\]"):
        estimator_names(experiment)


def test_digest_changes_with_the_config(tmp_path):
    a = load(_write(tmp_path, TABLE3))
    b = load(_write(tmp_path, TABLE3.replace("seed = 1991", "seed = 1992")))
    assert a.digest != b.digest and len(a.digest) == 64
