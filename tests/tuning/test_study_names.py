"""Study names: each one file name of its own."""

import pytest

from yawtune.errors import YawtuneError
from yawtune.tuning.study import STUDY_NAME_MAX, check_study_name, file_name


def test_file_names_of_study_names_are_one_to_one():
    names = ["a b", "a/b", "a;b", "a_b", "a%20b", "a%2Fb", ".x", "%2Ex", "x", "ü", "a__b", "../x"]
    files = [file_name(n) for n in names]
    assert len(set(files)) == len(names), files
    assert file_name("a_b") == "a_b" and file_name("a b") == "a%20b" and file_name("a/b") == "a%2Fb"
    assert file_name("ü") == "%C3%BC" and file_name(".x") == "%2Ex" and file_name("../x") == "%2E.%2Fx"
    assert all("/" not in f and not f.startswith(".") for f in files)


@pytest.mark.parametrize("name, contains", [
    ("a b", "not ' '"), ("a/b", "not '/'"), ("a;b", "not ';'"), (".x", "not a leading '.'"), ("", "give a study name"),
    ("x" * (STUDY_NAME_MAX + 1), f"the name is {STUDY_NAME_MAX + 1} characters long; give at most {STUDY_NAME_MAX}"),
])
def test_check_study_name_refuses_names_that_are_not_one_file_name(name, contains):
    with pytest.raises(YawtuneError) as exc:
        check_study_name(name)
    assert contains in str(exc.value) and exc.value.param == "study_name"


@pytest.mark.parametrize("name", ["mine", "thesis-rmse-20261222-120000", "a.b_c+d", "x" * STUDY_NAME_MAX])
def test_check_study_name_takes_safe_names_and_their_file_is_the_name(name):
    assert check_study_name(name) == name and file_name(name) == name
