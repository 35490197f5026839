"""The compiled path against the numpy reference: it answers the common cases itself, agrees to rounding, and
leaves everything else to the reference, which then gives its own errors, warnings and answers."""

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
from rounding import rotation_bound, rotation_condition

from rigidbench import estimators
from rigidbench.estimators import DegenerateInputError, InvalidInputError, backend
from rigidbench.estimators.compiled import METHODS, cache, entry, sums
from rigidbench.estimators.compiled.outcome import Status
from rigidbench.estimators.geometry import apply, homogeneous, random_rotations, rotation_about, rotation_error

kernels = entry.load()
driver = kernels.driver


def _directions(rng, R, count):
    n0 = rng.standard_normal((*R.shape[:-2], count, 3))
    n0 /= np.linalg.norm(n0, axis=-1, keepdims=True)
    return n0, n0 @ np.swapaxes(R, -1, -2)


def _case(rng, kind: str) -> dict:
    """Well-conditioned problems with noise, of the shapes and scales the lean entry takes."""
    batch = (40,) if "batch" in kind else ()
    if "large-batch" in kind:
        batch = (3, 70)
    n = {"tiny": 3, "large": 5000}.get(kind.split("-")[0], 30)
    model = rng.uniform(-1, 1, (*batch, n, 3))
    R, t = random_rotations(rng, batch), rng.uniform(-1, 1, (*batch, 3))
    measured = apply(homogeneous(R, t), model) + 0.01 * rng.standard_normal(model.shape)
    inputs = {"model_points": model, "measured_points": measured}
    if "offset" in kind:  # a cloud far from the origin: the reference point keeps the sums exact
        inputs = {k: v + 1e6 for k, v in inputs.items()}
    if "scaled" in kind:
        inputs = {k: v * 1e-40 for k, v in inputs.items()}
    if "weights" in kind:
        inputs["point_weights"] = rng.uniform(0.1, 3, (*batch, n))
    if "directions" in kind:
        inputs["model_directions"], inputs["measured_directions"] = _directions(rng, R, 4)
        inputs["direction_weights"] = rng.uniform(0.5, 2, (*batch, 4))
    if "shared" in kind:  # one model for every problem of the batch
        inputs["model_points"] = inputs["model_points"][0]
    return inputs


CASES = [
    "tiny",
    "points",
    "large",
    "offset",
    "scaled",
    "weights",
    "directions",
    "weights-directions",
    "batch",
    "batch-weights-directions",
    "batch-shared",
    "large-batch",
    "large-batch-directions",
]


def _arguments(inputs: dict) -> list:
    """The inputs in the order of `Kernels.estimate`."""
    order = (
        "model_points",
        "measured_points",
        "model_directions",
        "measured_directions",
        "point_weights",
        "direction_weights",
    )
    return [inputs.get(k) for k in order]


def _agree(T, reference, inputs):
    """Both within rounding of the same optimum: twice the rounding bound of an exact estimator (tests/rounding.py),
    kappa from the reference's data; the translation also carries the rotation's error times the centroid."""
    model, measured = np.broadcast_arrays(inputs["model_points"], inputs["measured_points"])
    n = model.shape[-2] + (inputs["model_directions"].shape[-2] if "model_directions" in inputs else 0)
    bound = 2 * rotation_bound(n, rotation_condition(model, measured))
    rotation = rotation_error(T[..., :3, :3], reference[..., :3, :3])
    assert (rotation <= bound).all(), f"{np.max(rotation / bound):.2f} times the bound"
    extent = np.abs(model).max(axis=(-2, -1)) + np.abs(measured).max(axis=(-2, -1))
    translation = np.linalg.norm(T[..., :3, 3] - reference[..., :3, 3], axis=-1)
    assert (translation <= bound * extent).all()


@pytest.mark.parametrize("kind", CASES)
@pytest.mark.parametrize("name", METHODS)
def test_the_kernel_answers_and_agrees_with_the_numpy_path(rng, name, kind):
    inputs = _case(rng, kind)
    outcome = kernels.estimate(METHODS.index(name), *_arguments(inputs))
    assert outcome.status is Status.SOLVED, "the compiled path left a well-conditioned problem to the numpy path"
    T = outcome.T
    with backend.use("numpy"):
        reference = estimators.get(name).estimate(**inputs)
    assert T.shape == reference.shape
    _agree(T, reference, inputs)
    np.testing.assert_array_equal(T, estimators.get(name).estimate(**inputs))  # what the registry returns


@pytest.mark.parametrize(
    "form", ["float32", "list", "strided", "masked", "broadcast-weights", "readonly", "big-endian"]
)
@pytest.mark.parametrize("name", METHODS)
def test_other_inputs_are_validated_then_solved_by_the_kernel(rng, name, form):
    inputs = _case(rng, "batch-weights")
    model, measured, weights = inputs["model_points"], inputs["measured_points"], inputs["point_weights"]
    if form == "float32":
        model, measured = model.astype(np.float32), measured.astype(np.float32)
    elif form == "list":
        model, measured = model.tolist(), measured.tolist()
    elif form == "strided":
        model, measured = np.asfortranarray(model), measured[:, ::-1][:, ::-1]
        model = np.asfortranarray(model)
    elif form == "masked":
        mask = np.zeros(model.shape, bool)
        mask[:, 3, 1] = True
        model = np.ma.masked_array(model, mask)
    elif form == "broadcast-weights":
        weights = weights[:1]
    elif form == "readonly":
        model.flags.writeable = False
    elif form == "big-endian":
        measured = measured.astype(">f8")
    signatures = _signatures()
    assert kernels.estimate(METHODS.index(name), model, measured, None, None, weights, None).status is Status.NOT_TAKEN
    problem = estimators.validate(model, measured, point_weights=weights)
    outcome = kernels.estimate_problem(METHODS.index(name), problem)
    assert outcome.status is Status.SOLVED
    T = outcome.T
    with backend.use("numpy"):
        reference = estimators.get(name).estimate(model, measured, point_weights=weights)
    _agree(T, reference, {"model_points": problem.model_points, "measured_points": problem.measured_points})
    assert _signatures() == signatures, "an input form made numba compile a new specialisation"


def _signatures() -> list:
    return [list(kernel.signatures) for kernel in kernels.entry_points]


def _bad_inputs(rng) -> dict[str, dict]:
    """Invalid and degenerate input of every kind the numpy path names."""
    model = rng.uniform(-1, 1, (10, 3))
    measured = model @ rotation_about([1, 2, 3], 0.5).T
    line = np.outer(np.linspace(-1, 1, 10), [1.0, 2, 3])
    nearly_line = line + 1e-6 * rng.standard_normal(line.shape)
    nan = model.copy()
    nan[4, 1] = np.nan
    n0 = np.eye(3)
    cases = {
        "nan": {"model_points": nan, "measured_points": measured},
        "inf": {"model_points": model, "measured_points": np.where(model > 0.9, np.inf, model)},
        "overflowing differences": {"model_points": model * 1.5e308, "measured_points": measured},
        "negative weight": {"model_points": model, "measured_points": measured, "point_weights": -np.ones(10)},
        "nan weight": {"model_points": model, "measured_points": measured, "point_weights": np.full(10, np.nan)},
        "zero weights": {"model_points": model, "measured_points": measured, "point_weights": np.zeros(10)},
        "no points": {"model_points": np.zeros((0, 3)), "measured_points": np.zeros((0, 3))},
        "one point": {"model_points": model[:1], "measured_points": measured[:1]},
        "collinear": {"model_points": line, "measured_points": line + 1},
        "coincident": {"model_points": np.ones((5, 3)), "measured_points": np.ones((5, 3))},
        "rank one": {"model_points": model, "measured_points": np.outer(model[:, 0], [1.0, 0, 0])},
        "mirror": {"model_points": model, "measured_points": model * [1, 1, -1.0]},
        "count mismatch": {"model_points": model, "measured_points": measured[:9]},
        "wrong width": {"model_points": model[:, :2], "measured_points": measured[:, :2]},
        "object dtype": {"model_points": model.astype(object), "measured_points": measured},
        "non-unit direction": {
            "model_points": model,
            "measured_points": measured,
            "model_directions": 2 * n0,
            "measured_directions": n0,
        },
        "nan direction": {
            "model_points": model,
            "measured_points": measured,
            "model_directions": np.full((3, 3), np.nan),
            "measured_directions": n0,
        },
        "zero direction weights": {
            "model_points": model,
            "measured_points": measured,
            "model_directions": n0,
            "measured_directions": n0,
            "direction_weights": np.zeros(3),
        },
        "batch with one degenerate": {
            "model_points": np.stack([model, line]),
            "measured_points": np.stack([measured, line]),
        },
        "batch with one nan": {
            "model_points": np.stack([model] * 3 + [nan] + [model] * 6),
            "measured_points": np.stack([measured] * 10),
        },
        "batch with one nearly collinear": {
            "model_points": np.stack([model] * 7 + [nearly_line] + [model] * 2),
            "measured_points": np.stack([measured] * 7 + [nearly_line + 1] + [measured] * 2),
        },
        "weights concentrate": {
            "model_points": model,
            "measured_points": measured,
            "point_weights": np.r_[1.0, 1.0, np.full(8, 1e-30)],
        },
    }
    return cases


def _outcome(name: str, inputs: dict, on_degenerate: str = "raise"):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            T = estimators.get(name).estimate(**inputs, on_degenerate=on_degenerate)
        except (InvalidInputError, DegenerateInputError) as error:
            return type(error).__name__, str(error), [str(w.message) for w in caught]
    return "answer", T, [str(w.message) for w in caught]


@pytest.mark.parametrize("on_degenerate", ["raise", "warn"])
@pytest.mark.parametrize("name", METHODS)
def test_bad_input_gets_the_same_error_or_answer_on_both_paths(rng, name, on_degenerate):
    for case, inputs in _bad_inputs(rng).items():
        compiled_outcome = _outcome(name, inputs, on_degenerate)
        with backend.use("numpy"):
            reference = _outcome(name, inputs, on_degenerate)
        assert compiled_outcome[0] == reference[0], case
        if reference[0] == "answer":
            if kernels.estimate(METHODS.index(name), *_arguments(inputs)).status is Status.DEFERRED:  # the reference
                np.testing.assert_array_equal(compiled_outcome[1], reference[1], err_msg=case)
            else:
                _agree(compiled_outcome[1], reference[1], inputs)
        else:
            assert compiled_outcome[1] == reference[1], case
        assert compiled_outcome[2] == reference[2], case


def test_ill_conditioned_problems_warn_as_on_the_numpy_path(rng):
    model = np.outer(np.linspace(-1, 1, 12), [1.0, 0, 0])
    model[:, 1:] += 1e-5 * rng.standard_normal((12, 2))  # nearly collinear: fixed only to about 1e-4 rad
    inputs = {"model_points": model, "measured_points": model @ rotation_about([0, 0, 1], 0.3).T}
    for name in METHODS:
        outcome = _outcome(name, inputs, "warn")
        with backend.use("numpy"):
            reference = _outcome(name, inputs, "warn")
        assert outcome[0] == reference[0] and outcome[2] == reference[2]
        if name != "horn-orthonormal":  # which refuses such data, on both paths
            assert outcome[0] == "answer" and "the data fix the rotation only to about" in outcome[2][0]
            np.testing.assert_array_equal(outcome[1], reference[1])


@pytest.mark.parametrize("scale", [1e-200, 1e150])
def test_extreme_scales_take_the_reference_path_exactly(rng, scale):
    model = rng.uniform(-1, 1, (20, 3)) * scale
    measured = model @ rotation_about([1, 0, 1], 1.0).T
    for name in METHODS:
        outcome = kernels.estimate(METHODS.index(name), model, measured, None, None, None, None)
        assert outcome.status is Status.DEFERRED
        with backend.use("numpy"):
            reference = estimators.get(name).estimate(model, measured)
        np.testing.assert_array_equal(estimators.get(name).estimate(model, measured), reference)


def test_threads_do_not_change_a_single_bit(rng):
    # Batches split over threads, and one large cloud's sums split into chunks over threads, add in a fixed order.
    model = rng.uniform(-1, 1, (2 * driver.PARALLEL_PROBLEMS, 30, 3))
    measured = model @ np.swapaxes(random_rotations(rng, (len(model),)), -1, -2) + 5.0
    empty = (
        entry._NO_BATCH_WEIGHTS,
        entry._NO_BATCH_DIRECTIONS,
        entry._NO_BATCH_DIRECTIONS,
        entry._NO_BATCH_WEIGHTS,
    )
    serial, threaded = np.empty((len(model), 4, 4)), np.empty((len(model), 4, 4))
    solved = np.empty(len(model), np.bool_)
    assert driver.solve_batch(0, model, measured, *empty, serial, solved) == 0
    assert driver.solve_batch_parallel(0, model, measured, *empty, threaded, solved) == 0
    np.testing.assert_array_equal(serial, threaded)
    cloud = rng.uniform(-1, 1, (sums.PARALLEL_POINTS + 12345, 3))
    moved = cloud @ rotation_about([1, 2, 2], 2.0).T + 3.0
    weights = rng.uniform(0.5, 1.5, len(cloud))
    outputs = []
    for parallel in (False, True):
        out = np.empty(sums.SIZE)
        assert sums.fill(cloud, moved, weights, np.empty((0, 3)), np.empty((0, 3)), np.empty(0), out, parallel)
        outputs.append(out)
    np.testing.assert_array_equal(*outputs)


def test_a_single_call_is_exactly_the_same_problem_in_a_batch(rng):
    model = rng.uniform(-1, 1, (100, 30, 3))
    measured = model @ np.swapaxes(random_rotations(rng, (100,)), -1, -2) + 0.01 * rng.standard_normal(model.shape)
    for name in METHODS:
        batch = estimators.get(name).estimate(model, measured)
        single = np.stack([estimators.get(name).estimate(model[i], measured[i]) for i in range(0, 100, 7)])
        np.testing.assert_array_equal(single, batch[::7])


def test_a_batch_the_kernel_answers_in_part_is_completed_by_the_numpy_path(rng):
    model = rng.uniform(-1, 1, (100, 30, 3))
    model[[5, 60]] *= 1e-200  # outside the kernel's range: left to the numpy path
    measured = model @ np.swapaxes(random_rotations(rng, (100,)), -1, -2) + 1e-3 * model
    for name in METHODS:
        outcome = kernels.estimate(METHODS.index(name), model, measured, None, None, None, None)
        assert outcome.status is Status.PARTIAL
        left = list(outcome.deferred)
        assert set(left) == {5, 60}
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # every deferred problem is solvable alone: no warning either
            batch = estimators.get(name).estimate(model, measured)
        with backend.use("numpy"):
            np.testing.assert_array_equal(batch[left], estimators.get(name).estimate(model[left], measured[left]))
        for i in set(range(100)) - set(left):
            np.testing.assert_array_equal(batch[i], estimators.get(name).estimate(model[i], measured[i]))


@pytest.mark.parametrize("kind", ["three points", "nearly collinear"])
def test_small_spectral_gaps_are_solved_by_the_kernel_not_deferred(rng, kind):
    # Minimal and nearly collinear problems leave the top eigenvalue of N close to the next one, relative to N:
    # where Newton's eigenvector is not accurate the kernel falls back to Jacobi, as the numpy path does to eigh.
    count = 2000
    if kind == "three points":
        model = rng.uniform(-1, 1, (count, 3, 3))
    else:
        model = np.linspace(-1, 1, 12)[:, None] * rng.standard_normal((count, 1, 3))
        model += 1e-3 * rng.standard_normal(model.shape)
    measured = model @ np.swapaxes(random_rotations(rng, (count,)), -1, -2) + 1e-3 * rng.standard_normal(model.shape)
    # horn-orthonormal refuses nearly collinear data on both paths (M^T M squares the condition number).
    for name in METHODS if kind == "three points" else [m for m in METHODS if m != "horn-orthonormal"]:
        outcome = kernels.estimate(METHODS.index(name), model, measured, None, None, None, None)
        assert outcome.status in (Status.SOLVED, Status.PARTIAL)
        T = outcome.T
        solved = np.ones(count, bool)
        solved[outcome.deferred] = False
        assert solved.sum() >= 0.99 * count, f"{name}: {count - solved.sum()} of {count} left to the numpy path"
        with backend.use("numpy"):
            reference = estimators.get(name).estimate(model, measured)
        _agree(T[solved], reference[solved], {"model_points": model[solved], "measured_points": measured[solved]})


def test_the_cache_is_keyed_by_every_source_the_kernels_read(tmp_path, monkeypatch):
    source = tmp_path / "constants.py"
    source.write_text("LIMIT = 1e-6\n")
    monkeypatch.setattr(cache, "SOURCES", (*cache.SOURCES, source))
    before = cache.fingerprint()
    source.write_text("LIMIT = 1e-7\n")
    assert cache.fingerprint() != before
    assert {p.name for p in cache.SOURCES} >= {"sums.py", "moments.py", "conditioning.py", "linalg.py"}
    monkeypatch.setenv("RIGIDBENCH_CACHE_DIR", str(tmp_path))
    assert cache.directory().parent == tmp_path / "kernels"


def test_backend_selection():
    assert backend.current() in backend.BACKENDS
    with backend.use("numpy"):
        assert backend.current() == "numpy" and backend.kernels() is None
        with backend.use("compiled"):
            assert backend.kernels() is kernels
        assert backend.current() == "numpy"
    with pytest.raises(ValueError, match="unknown backend 'fast'"):
        backend.select("fast")


def _python(code: str, **environment) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, **environment}
    )


def test_without_numba_the_numpy_path_runs_with_a_warning_or_an_explicit_error():
    code = (
        "import sys; sys.modules['numba'] = None\n"
        "import warnings, numpy as np\nfrom rigidbench import estimators\n"
        "from rigidbench.estimators import backend\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    T = estimators.get('dq').estimate(np.eye(3), np.eye(3) + 1)\n"
        "print(backend.current(), any('numba is not available' in str(w.message) for w in caught), T[0, 3])\n"
    )
    result = _python(code, RIGIDBENCH_BACKEND="")
    assert result.stdout.split() == ["numpy", "True", "1.0"], result.stderr
    explicit = _python(code, RIGIDBENCH_BACKEND="compiled")
    assert "the compiled backend needs numba" in explicit.stderr
    assert "unknown backend 'gpu'" in _python("from rigidbench import estimators", RIGIDBENCH_BACKEND="gpu").stderr


def _partly_deferred(rng, shape: tuple[int, ...], odd: dict, directions: bool = False) -> dict:
    """Well-conditioned problems of a batch, but for the problems at the indices of `odd` (index -> model points),
    which the kernel leaves to the numpy path."""
    model = rng.uniform(-1, 1, (*shape, 12, 3))
    for index, points in odd.items():
        model[index] = points
    R = random_rotations(rng, shape)
    inputs = {"model_points": model, "measured_points": model @ np.swapaxes(R, -1, -2) + 1.0}
    if directions:
        inputs["model_directions"], inputs["measured_directions"] = _directions(rng, R, 2)
        for index in odd:  # two parallel directions: they fix nothing on their own
            inputs["model_directions"][index] = inputs["model_directions"][index][0]
            inputs["measured_directions"][index] = inputs["measured_directions"][index][0]
    return inputs


def _deferred(name: str, inputs: dict) -> list:
    outcome = kernels.estimate(METHODS.index(name), *_arguments(inputs))
    assert outcome.status is Status.PARTIAL, "not a partly deferred batch"
    return [tuple(int(i) for i in np.unravel_index(k, outcome.batch_shape)) for k in outcome.deferred]


@pytest.mark.parametrize("on_degenerate", ["raise", "warn"])
def test_a_methods_own_refusal_in_a_partly_deferred_batch_names_its_index_in_the_whole_batch(rng, on_degenerate):
    line = np.outer(np.linspace(-1, 1, 12), [1.0, 2, 3])
    cases = {
        # fixed by the data to about 2e-8 rad, but M^T M squares their condition number past the method's limit
        "horn-orthonormal": ({}, line + 3e-3 * rng.standard_normal(line.shape)),
        # collinear points and parallel directions: the joint problem is fixed, neither separate one
        "faugeras-hebert": ({"directions": True}, line),
    }
    for name, (options, points) in cases.items():
        inputs = _partly_deferred(rng, (4,), {2: points}, **options)
        assert _deferred(name, inputs) == [(2,)]
        outcome = _outcome(name, inputs, on_degenerate)
        with backend.use("numpy"):
            reference = _outcome(name, inputs, on_degenerate)
        assert outcome[0] == reference[0] == "DegenerateInputError", name
        assert outcome[1] == reference[1] and outcome[1].startswith("problem (2,) of a batch of shape (4,): ")
        assert outcome[2] == reference[2] == []


@pytest.mark.parametrize("on_degenerate", ["raise", "warn"])
@pytest.mark.parametrize("name", METHODS)
def test_a_warn_batch_answers_its_well_conditioned_problems_as_their_single_calls(rng, name, on_degenerate):
    # Nearly collinear problems, fixed only to about 1e-4 rad, at (1, 2) and (2, 0) of a (3, 4) batch.
    ill = {}
    for index in ((1, 2), (2, 0)):
        ill[index] = np.outer(np.linspace(-1, 1, 12), [1.0, 0, 0])
        ill[index][:, 1:] += 1e-5 * rng.standard_normal((12, 2))
    inputs = _partly_deferred(rng, (3, 4), ill)
    assert _deferred(name, inputs) == list(ill)
    outcome = _outcome(name, inputs, on_degenerate)
    with backend.use("numpy"):
        reference = _outcome(name, inputs, on_degenerate)
    assert outcome[0] == reference[0] and outcome[2] == reference[2]
    if outcome[0] != "answer":  # refused (on_degenerate="raise", or horn-orthonormal, which cannot resolve these)
        assert outcome[1] == reference[1] and outcome[1].startswith("problem (1, 2) of a batch of shape (3, 4): ")
        return
    assert len(outcome[2]) == 1 and outcome[2][0].startswith("2 of 12 problems: problem (1, 2) of a batch of shape")
    _agree(outcome[1], reference[1], inputs)
    for index in np.ndindex(3, 4):
        single = {k: v[index] for k, v in inputs.items()}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", estimators.IllConditionedWarning)
            np.testing.assert_array_equal(
                outcome[1][index], estimators.get(name).estimate(**single, on_degenerate="warn")
            )
