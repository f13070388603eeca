"""The synthetic lab: simulated demonstrators pouring in the physics of :mod:`pourbench.sim`,
recorded as raw sensor streams and ingested by :mod:`pourbench.data` as a real lab's would be.

Modules: ``_demonstrator`` (the lab's people: feedback policies on what a person senses)
<- ``_synthetic`` (the lab's design: cups, containers, sessions, batches; the lab run);
``_sensors`` (the raw streams its instruments record) <- ``_synthetic``, ``_again``;
``_lab_v1/`` (the first lab, frozen verbatim so that its dataset reproduces bit for bit);
``_again`` (each trial demonstrated again: the human reference of the report).
The lab is the benchmark's ground truth; methods never see it (``PourDataset.recorded()``).
"""

from ._again import AGAIN_STREAM, demonstrate_again
from ._demonstrator import SUBJECTS, SubjectStyle, simulate_demonstrations
from ._synthetic import (CONTAINERS, CUPS, GROUND_TRUTH_COLUMNS, LAB_VERSION, LAB_VERSIONS, lab_fingerprint,
                         simulate_lab, synthetic_dataset)

__all__ = [
    "synthetic_dataset", "simulate_lab", "lab_fingerprint", "LAB_VERSION", "LAB_VERSIONS", "GROUND_TRUTH_COLUMNS",
    "CUPS", "CONTAINERS",
    # the lab's demonstrators
    "SubjectStyle", "SUBJECTS", "simulate_demonstrations",
    # the human reference: each trial demonstrated again
    "demonstrate_again", "AGAIN_STREAM",
]
