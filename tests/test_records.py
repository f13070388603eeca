"""The job record: one dataclass, one reader and writer, a schema version."""

import json

import pytest

from pourbench.eval import JobRecord, NewerRecordError, load_records, read_job
from pourbench.eval.records._records import SCHEMA_VERSION, write_job


def _record(**kw):
    base = dict(key="abc123", status="ok", method="dmp", split="cup", fold=["cup3"], seed=0, env="physics",
                preset="default", metrics={"w1_ratio": 0.5}, n_train=10, n_test=3)
    return JobRecord(**{**base, **kw})


def test_write_then_read_gives_the_same_record(tmp_path):
    rec = _record(per_trial={"trial_id": ["a", "b"], "paired_dtw": [0.1, 0.2]}, timing={"fit_s": 1.5})
    p = write_job(rec, tmp_path / "dmp__cup__cup3__s0__abc123.json")
    back = read_job(p)
    assert back == rec and back.schema == SCHEMA_VERSION and back.fold_name == "cup3"
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind


def test_files_from_before_the_schema_field_read_as_version_1(tmp_path):
    d = json.loads(_record().to_json())
    del d["schema"]
    p = tmp_path / "x__abc123.json"
    p.write_text(json.dumps(d))
    assert read_job(p).schema == 1


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(schema=SCHEMA_VERSION + 1), "upgrade pourbench"),
    (lambda d: d.pop("method"), "missing method"),
    (lambda d: d.update(metrics=None), "no metrics"),
    (lambda d: d.update(key="zzz"), "key does not match"),
])
def test_bad_files_are_refused_naming_the_file(tmp_path, change, message):
    d = json.loads(_record().to_json())
    change(d)
    p = tmp_path / "x__abc123.json"
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=message) as err:
        read_job(p)
    assert str(p) in str(err.value)


def test_a_newer_schema_is_refused_as_newer_not_corrupt(tmp_path):
    d = json.loads(_record().to_json())
    p = tmp_path / "x__abc123.json"
    p.write_text(json.dumps({**d, "schema": SCHEMA_VERSION + 1}))
    with pytest.raises(NewerRecordError, match="upgrade pourbench") as err:
        read_job(p)
    assert err.value.schema == SCHEMA_VERSION + 1 and isinstance(err.value, ValueError)
    p.write_text(json.dumps({**d, "schema": "two"}))  # not a schema at all: corrupt
    with pytest.raises(ValueError, match="corrupt result file .*schema 'two' is not a whole number") as err:
        read_job(p)
    assert not isinstance(err.value, NewerRecordError)


def test_load_records_sorts_ok_from_failed_and_skips_corrupt(tmp_path):
    write_job(_record(), tmp_path / "a__abc123.json")
    write_job(_record(key="def456", status="failed", metrics=None, error="boom"), tmp_path / "b__def456.json")
    (tmp_path / "c__ghi789.json").write_text("{not json")
    ok, failed = load_records(sorted(tmp_path.glob("*.json")) + [tmp_path / "missing.json"])
    assert [r.key for r in ok] == ["abc123"] and [r.error for r in failed] == ["boom"]


def test_a_method_with_invalid_trials_is_marked_and_still_found_by_the_verdict():
    """Every record of a label with an invalid trial in any of them is reported as
    ``label [invalid trials]``; the paper's verdict (which names the method) still finds it."""
    import dataclasses

    from pourbench.eval.records._records import INVALID_MARK, label_by_config, reported_label
    from pourbench.eval.report._verdict import verdict_markdown
    from tests.fakes import fake_record

    spread = [(i - 1000) / 1e5 for i in range(2000)]  # each job's W1-ratio replicates: +- 0.01
    records = [dataclasses.replace(fake_record(m, "cup", s, w1, [1.0, 2.0, 3.0]),
                                   extra={"bootstrap": {"w1_ratio": {"replicates": [w1 + d for d in spread]}}})
               for m, w1 in (("lstm", 0.3), ("dmp", 0.6)) for s in (0, 1)]
    records[1].extra["invalid_trials"] = ["t2"]  # one lstm seed, one trial
    labels = [r.method for r in label_by_config(records)]
    assert labels == [f"lstm {INVALID_MARK}"] * 2 + ["dmp"] * 2
    assert [r.method for r in label_by_config(label_by_config(records))] == labels  # labelled once, marked once
    assert reported_label(set(labels), "lstm") == f"lstm {INVALID_MARK}" and reported_label(set(labels), "dmp") == "dmp"
    rule = {"method": "lstm", "success_below": 0.5, "failure_above": 1.0, "paper": {"cup": "success"}}
    text = "\n".join(verdict_markdown(records, rule))
    assert f"| lstm {INVALID_MARK} W1-ratio |" in text and "| cup | success | 0.3" in text, text
