"""The mutation check's own table (tests/mutants.py) stays runnable: every mutant's anchor text
occurs exactly once in its file, its replacement changes that text, and every test it names
exists, so a moved line or a renamed test fails here instead of stopping the slow check."""
import importlib.util
import re

import pytest

from helpers import ROOT

_spec = importlib.util.spec_from_file_location("mutants", ROOT / "tests" / "mutants.py")
mutants = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mutants)


@pytest.mark.parametrize("name", sorted(mutants.MUTANTS))
def test_every_mutant_has_one_anchor_and_existing_tests(name):
    path, text, replacement, _, tests = mutants.MUTANTS[name]
    assert (ROOT / path).read_text().count(text) == 1, f"{name}: anchor not found exactly once in {path}"
    assert replacement != text
    assert tests
    for test_id in tests:
        file, _, function = test_id.partition("::")
        source = (ROOT / file).read_text()
        assert re.search(rf"^def {re.escape(function)}\(", source, re.M), f"{name}: no {test_id}"


def test_the_copy_holds_the_files_a_mutant_edits_and_its_tests():
    files = set(mutants.tracked_and_new_files())
    for path, _, _, _, tests in mutants.MUTANTS.values():
        assert path in files
        assert {t.partition("::")[0] for t in tests} <= files
