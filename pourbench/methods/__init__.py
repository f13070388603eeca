"""Trajectory generators."""


def registry_report() -> str:
    return "no methods yet"
