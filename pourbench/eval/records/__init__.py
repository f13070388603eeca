"""The job record and every read and write of result files.

One module, ``_records``: :class:`JobRecord` (schema, validation), atomic writes, reading a
results folder, and the configuration identity that keeps records of different configs of
one method apart (:func:`config_id`, :func:`label_by_config`).
"""

from ._records import (REFERENCE, SCHEMA_VERSION, JobRecord, config_id, contenders, is_reference, job_files,
                       label_by_config, load_records, read_job, with_metric, write_job)

__all__ = ["JobRecord", "SCHEMA_VERSION", "read_job", "write_job", "load_records", "job_files", "config_id",
           "label_by_config", "with_metric", "REFERENCE", "is_reference", "contenders"]
