"""Datasets: the data model, raw ingest, file formats and splits (any lab's, or the
synthetic one's: :mod:`pourbench.lab`).

Modules depend one way: ``_schema`` (the data model) <- ``_limits`` (physical ranges)
<- ``_csv`` (reading a CSV, naming the bad cell) <- ``_ingest`` (raw sensor streams) <-
``_io`` (file formats), ``_splits``.
"""

from ._ingest import (LEVEL_SAMPLES, RawTrial, ingest, ingest_dir, read_raw_dir, roll_for_tilt, tilt_from_orientation,
                      write_raw_dir)
from ._io import load, save, write_csv_dir
from ._limits import DEFAULT_LIMITS, DataLimits, check_limits, parse_limit_items
from ._schema import (CONTEXT_FIELDS, DT, FEATURES, HELD_TAIL_STEPS, IDENTITY_FIELDS, RECORDED_META, PourDataError,
                      PourDataset, data_notes, fill_identities)
from ._splits import DEFAULT_FOLDS, MIN_TRAIN_TRIALS, SPLITS, default_fold, folds, split, split_kinds, training_notes

__all__ = [
    # the data model
    "PourDataset", "PourDataError", "FEATURES", "CONTEXT_FIELDS", "IDENTITY_FIELDS", "RECORDED_META", "DT",
    "fill_identities",
    # files
    "load", "save", "write_csv_dir",
    # checks on input data
    "DataLimits", "DEFAULT_LIMITS", "check_limits", "parse_limit_items",
    # notes on data that passes the checks, for a run's report
    "data_notes", "HELD_TAIL_STEPS", "training_notes", "MIN_TRAIN_TRIALS",
    # raw sensor streams
    "RawTrial", "LEVEL_SAMPLES", "ingest",
    "ingest_dir", "read_raw_dir", "write_raw_dir", "tilt_from_orientation", "roll_for_tilt",
    # splits
    "SPLITS", "DEFAULT_FOLDS", "default_fold", "folds", "split", "split_kinds",
]
