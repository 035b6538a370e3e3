import pytest

from tests.small_datasets import make_small_datasets


@pytest.fixture(scope="package")
def small(example_session, tmp_path_factory):
    return make_small_datasets(example_session, tmp_path_factory.mktemp("interop"))
