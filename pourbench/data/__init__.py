"""Datasets: the data model, the synthetic lab, raw ingest, file formats and splits."""

from ._io import load, save, write_csv_dir
from ._ingest import RawTrial, ingest, ingest_dir, read_raw_dir, write_raw_dir
from ._schema import CONTEXT_FIELDS, DT, FEATURES, PourDataError, PourDataset
from ._splits import DEFAULT_FOLDS, SPLITS, folds, split
from ._synthetic import CONTAINERS, CUPS, simulate_lab, synthetic_dataset

__all__ = [
    "PourDataset", "PourDataError", "FEATURES", "CONTEXT_FIELDS", "DT", "load", "save",
    "write_csv_dir", "RawTrial", "ingest", "ingest_dir", "read_raw_dir", "write_raw_dir",
    "SPLITS", "DEFAULT_FOLDS", "folds", "split", "synthetic_dataset", "simulate_lab", "CUPS",
    "CONTAINERS",
]
