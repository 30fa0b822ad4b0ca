"""Test modules are imported by basename (pytest's default import mode, no packages): two test
files of one name in different folders stop the whole collection. Keep every basename unique."""

from collections import Counter
from pathlib import Path

TESTS = Path(__file__).resolve().parents[2]


def test_every_test_module_basename_is_unique():
    names = Counter(p.name for p in TESTS.rglob("*.py") if p.name != "conftest.py" and p.name != "__init__.py")
    dupes = {n: sorted(str(p.relative_to(TESTS)) for p in TESTS.rglob(n)) for n, c in names.items() if c > 1}
    assert not dupes, f"test modules sharing a basename (rename one): {dupes}"
