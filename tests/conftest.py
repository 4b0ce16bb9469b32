"""Test order: the longest files first, so that the two workers of ``pytest -n 2 --dist loadfile`` end together.

pytest-xdist hands whole files to its workers in collection order, each worker taking the
next file when it is done. Collected alphabetically, a file of one or two minutes (the
diagnosis fixtures, the cache test's child processes) could start last and run alone
while the other worker sits idle. Started first, they run beside the short files, which
then fill in the end on both workers. The order changes no test's outcome: every file
sets up its own data and fixtures. The list is by measured wall time (``--durations``);
a file not in it keeps its place after these.
"""

LONGEST_FIRST = ["test_diagnosis.py", "test_diagnosis_mismatch.py", "test_kernel_cache.py", "test_cli.py",
                 "test_experiment.py", "test_twin.py", "test_report.py", "test_measured.py", "test_posterior.py"]


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        name = item.path.name
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)

    items.sort(key=rank)  # stable: within a file, and among the other files, the collected order stays
