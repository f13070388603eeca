"""Datasets: the data model, the synthetic lab, raw ingest, file formats and splits.

Modules depend one way: ``_schema`` (the data model) <- ``_ingest`` (raw sensor
streams) <- ``_io`` (file formats), ``_splits``; ``_synthetic`` (the lab) uses
``_ingest`` and :mod:`pourbench.sim`.
"""

from ._ingest import (RawTrial, ingest, ingest_dir, read_raw_dir, roll_for_tilt, tilt_from_orientation,
                      write_raw_dir)
from ._io import load, save, write_csv_dir
from ._schema import (CONTEXT_FIELDS, DT, FEATURES, IDENTITY_FIELDS, RECORDED_META, PourDataError, PourDataset,
                      fill_identities)
from ._splits import DEFAULT_FOLDS, SPLITS, default_fold, folds, split
from ._synthetic import (CONTAINERS, CUPS, GROUND_TRUTH_COLUMNS, LAB_VERSION, LAB_VERSIONS, lab_fingerprint,
                         simulate_lab, synthetic_dataset)

__all__ = [
    # the data model
    "PourDataset", "PourDataError", "FEATURES", "CONTEXT_FIELDS", "IDENTITY_FIELDS", "RECORDED_META", "DT",
    "fill_identities",
    # files
    "load", "save", "write_csv_dir",
    # raw sensor streams
    "RawTrial", "ingest", "ingest_dir", "read_raw_dir", "write_raw_dir", "tilt_from_orientation", "roll_for_tilt",
    # splits
    "SPLITS", "DEFAULT_FOLDS", "default_fold", "folds", "split",
    # the synthetic lab
    "synthetic_dataset", "simulate_lab", "lab_fingerprint", "LAB_VERSION", "LAB_VERSIONS", "GROUND_TRUTH_COLUMNS",
    "CUPS", "CONTAINERS",
]
