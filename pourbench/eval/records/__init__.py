"""The job record and every read and write of result files.

``_records``: :class:`JobRecord` (schema, validation), atomic writes, reading a results
folder, and the labels records are reported under: different configs of one method kept
apart, a method with invalid trials marked (:func:`config_id`, :func:`label_by_config`);
``_selection``: one comparison
out of a folder (one dataset and pourbench version; the records of any other, or of a
newer pourbench or schema, left out with a note and left in place); and the manifest of
what pourbench wrote into a folder (``pourbench._manifest``: never over a file it did not write).
"""

from ._records import (INVALID_MARK, REFERENCE, SCHEMA_VERSION, JobRecord, NewerRecordError, config_id, contenders,
                       is_reference, job_files, label_by_config, load_records, read_job, reported_label, with_metric,
                       write_job)
from ..._manifest import MANIFEST, ForeignFileError, claim, overwriting, written_by_pourbench
from ._selection import RecordSelection, is_newer_version, load_comparison, select_comparison

__all__ = ["JobRecord", "SCHEMA_VERSION", "read_job", "write_job", "load_records", "job_files", "config_id",
           "label_by_config", "with_metric", "REFERENCE", "is_reference", "contenders", "NewerRecordError",
           "RecordSelection", "select_comparison", "load_comparison", "is_newer_version", "INVALID_MARK",
           "reported_label", "MANIFEST", "ForeignFileError", "claim", "overwriting", "written_by_pourbench"]
