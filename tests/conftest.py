"""Suite-wide: the order files are handed to the pytest workers."""

from __future__ import annotations

# The files that take longest (whole tiny-cell runs, measured with --durations), longest
# first. pytest-xdist (--dist loadfile, as `make test` runs it) hands files out in collection
# order, two to each worker at the start and then one as a worker finishes one, so these start
# at once on both workers and the many short files fill in at the end; in path order they came
# last and one worker ran the long tail alone. The second file is the energy ledger's, not
# another of plain ring-cell runs: the ring cell's kernel compiles once, on the first worker,
# while the second compiles the ledger's variant (with the calibration second, both workers
# compiled the same kernel side by side: measured with a plugin counting Numba's cache misses
# per test).
LONGEST_FIRST = (
    "ringshear/test_study.py",
    "ringshear/test_energy_ledger.py",
    "ringshear/test_protocol.py",
    "ringshear/test_calibrate.py",
    "ringshear/test_flow_function.py",
    "ringshear/test_cell.py",
    "chute/test_chute.py",
)


def pytest_collection_modifyitems(session, config, items):
    def rank(item) -> int:
        path = item.nodeid.split("::")[0]
        for k, name in enumerate(LONGEST_FIRST):
            if path.endswith(name):
                return k
        return len(LONGEST_FIRST)

    items.sort(key=rank)  # stable: the rest keep their order
