"""Evaluation: DTW, histogram scores, outcome metrics, the harness and figures."""

from ._dtw import dtw, dtw_matrix, dtw_pairs

__all__ = ["dtw", "dtw_matrix", "dtw_pairs"]
