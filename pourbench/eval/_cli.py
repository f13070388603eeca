"""CLI commands of the evaluation side (``run``, ``figures``)."""


def add_eval_commands(sub) -> None:
    return None
