"""The fuzz suite of issue 18 (hypothesis): bad option values and bad files for every
``bearing_model`` command and the rig commands (``vfs replay``, ``vfs rig-sim``: safety settings,
protocol and rig files, rig-log paths) and study files, output paths that would destroy data,
FMU misuse, and unit slips of every physical option and column (issue 29,
test_fuzz_units.py). Bounded for CI:
each test runs ``fuzzlib.EXAMPLES`` hypothesis examples (derandomized), about a minute in all;
``VFS_FUZZ=slow`` runs ten times as many, random, and the ``slow``-marked test_fuzz_long.py does
that in a subprocess when the marker is selected:

    VFS_FUZZ=slow .venv/bin/python -m pytest -q tests/fuzz  # slow
    .venv/bin/python -m pytest -q -m slow tests/fuzz  # slow

The session ends with the count of cases tried and held, per contract class (printed by
tests/conftest.py, summed over the pytest-xdist workers).
"""

