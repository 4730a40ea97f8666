import pytest

from retime_synth import Case, make_case


@pytest.fixture(scope="session")
def case() -> Case:
    return make_case()
