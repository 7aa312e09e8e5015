"""Parametric studies at scale on dask.distributed (issue 8): the seed's Chapter 6 study.

* :mod:`.definition` — study files (grid, record sets, structure, engine) and their hash;
* :mod:`.runner` — records, chunk tasks, the resumable Parquet dataset (:func:`run_study`);
* :mod:`.report` — box plots and COV against period (Fig. 6.3, 6.5, 6.12, 6.13) and Table 6.1.

See docs/study.md.
"""

from .definition import SEED_TABLE_6_1, design_grid, load_study, normalise_study, study_hash
from .runner import NONDETERMINISTIC_COLUMNS, build_records, plan_chunks, read_table, run_study

__all__ = [
    "SEED_TABLE_6_1", "design_grid", "load_study", "normalise_study", "study_hash",
    "NONDETERMINISTIC_COLUMNS", "build_records", "plan_chunks", "read_table", "run_study",
]
