"""The job record and every read and write of result files.

``_records``: :class:`JobRecord` (schema, validation), atomic writes, reading a results
folder, and the labels records are reported under: different configs of one method kept
apart, a method with invalid trials marked (:func:`config_id`, :func:`label_by_config`);
``_selection``: one comparison
out of a folder (one dataset and pourbench version; the records of any other, or of a
newer pourbench or schema, left out with a note and left in place); and the manifest of
what pourbench wrote into a folder (``pourbench._manifest``: never over a file it did not write).
"""

from .. import _deprecated

__all__: list[str] = []  # an internal layer: its names are imported from pourbench.eval or from their modules
__getattr__ = _deprecated.module_getattr(__name__)
