"""Frozen outputs: a DP3 and an iDP3 forward pass and action chunk, and a VAO-on generated episode of the
bundled example, equal the committed golden files within their tolerances (``tests/golden/cases.py``).

A failure means the numbers changed. If that is intended, regenerate the file with
``python -m tests.golden.regenerate NAME`` and commit it with the change that moved them.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.golden.cases import CASES, Case


def assert_matches(case: Case, actual: dict[str, np.ndarray], golden: dict[str, np.ndarray]) -> None:
    """The same arrays (names, shapes, dtypes) as ``golden``, equal within ``case``'s tolerance."""
    hint = f"numbers of {case.name!r} changed; if intended: python -m tests.golden.regenerate {case.name}"
    assert sorted(actual) == sorted(golden), f"{hint}: arrays {sorted(actual)} vs {sorted(golden)}"
    for key, want in golden.items():
        got = actual[key]
        assert (got.shape, got.dtype) == (want.shape, want.dtype), f"{hint}: {key} {got.shape} {got.dtype}"
        if want.dtype.kind in "fc":
            np.testing.assert_allclose(got, want, rtol=case.rtol, atol=case.atol, err_msg=f"{hint}: {key}")
        else:
            np.testing.assert_array_equal(got, want, err_msg=f"{hint}: {key}")


def golden(case: Case) -> dict[str, np.ndarray]:
    with np.load(case.path) as f:
        return {k: f[k] for k in f.files}


@pytest.fixture(scope="module", params=sorted(CASES))
def computed(request: pytest.FixtureRequest) -> tuple[Case, dict[str, np.ndarray]]:
    case = CASES[request.param]
    return case, case.compute()


def test_outputs_equal_the_golden_files(computed: tuple[Case, dict[str, np.ndarray]]) -> None:
    case, actual = computed
    assert_matches(case, actual, golden(case))


def test_a_change_beyond_the_tolerance_fails_the_comparison(
    computed: tuple[Case, dict[str, np.ndarray]],
) -> None:
    case, actual = computed
    key = next(k for k, v in actual.items() if v.dtype.kind == "f")
    moved = dict(actual)
    moved[key] = actual[key].copy()
    moved[key].flat[0] += 10 * (case.atol + case.rtol * abs(actual[key].flat[0]))
    with pytest.raises(AssertionError, match=f"numbers of {case.name!r} changed"):
        assert_matches(case, moved, actual)
