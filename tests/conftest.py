"""Test order: the longest files first, so that the two workers of ``pytest -n 2 --dist loadfile`` end together.

pytest-xdist hands whole files to its workers, each worker taking the next file when it is
done; by default the files with the most tests first, so the cache test (one test, 50 s of
child processes) started last and ran alone for its 50 s while the other worker sat idle
(measured with ``-v``). With ``--no-loadscope-reorder`` (the Makefile's test command) they go
in collection order, which this hook sets: the long files first, beside each other and the
short files, which then fill in the end on both workers. The order changes no test's outcome: every file
sets up its own data and fixtures. The list is by measured wall time (``--durations``);
a file not in it keeps its place after these.
"""

import pytest

from workbench import registry

# measured in session 41 (junit times summed per file, a working copy on a loaded machine): 535, 487, 168,
# 167, 157, 147, 99, 93, 81, 68, 47 s for the first eleven (session 25's fresh clone had test_effects and
# test_impact_case high, which compile kernels of their own there: an effect list's, the other impact models')
LONGEST_FIRST = ["test_diagnosis.py", "test_diagnosis_mismatch.py", "test_kernel_cache.py", "test_registry.py",
                 "test_posterior.py", "test_experiment.py", "test_safety.py", "test_plausibility.py", "test_cli.py",
                 "test_diagnosis_warnings.py", "test_one_vehicle.py", "test_effects.py", "test_impact_case.py",
                 "test_measured.py", "test_twin.py", "test_report.py", "test_alternatives.py"]


@pytest.fixture
def fake_group(monkeypatch):
    """Replace the installed entry points of the plugin groups by a list we control (the registry's caches
    cleared around it): tests/test_registry.py, tests/test_plugin_fields.py."""

    def install(eps):
        registry._registered.cache_clear()
        registry.load.cache_clear()
        monkeypatch.setattr(registry, "entry_points", lambda group: [e for e in eps if e.group == group])

    yield install
    registry._registered.cache_clear()
    registry.load.cache_clear()


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        name = item.path.name
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)

    items.sort(key=rank)  # stable: within a file, and among the other files, the collected order stays
