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

# measured on a fresh clone after ``workbench precompile`` (session 25, junit times summed per file):
# 117, 106, 67, 54, 35, 30, 25, 24, 17, 13, 12 s; test_effects and test_impact_case compile kernels of
# their own there (an effect list's own kernel, the other impact models)
LONGEST_FIRST = ["test_diagnosis.py", "test_diagnosis_mismatch.py", "test_kernel_cache.py", "test_effects.py",
                 "test_experiment.py", "test_cli.py", "test_twin.py", "test_impact_case.py", "test_measured.py",
                 "test_report.py", "test_alternatives.py", "test_posterior.py"]


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        name = item.path.name
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)

    items.sort(key=rank)  # stable: within a file, and among the other files, the collected order stays
