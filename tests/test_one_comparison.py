"""One folder, one comparison (issue 34, item 4): records of another dataset or pourbench
version in a results folder are left in place, named in a note, and never averaged with
the others; records of a newer pourbench or schema are never deleted."""

import json
from dataclasses import replace

import pandas as pd
import pytest

from pourbench import __version__
from pourbench.cli import main
from pourbench.eval import JobRecord, NewerRecordError, job_files, load_comparison, read_job, write_outputs
from pourbench.eval.records._records import write_job
from pourbench.eval.records._selection import is_newer_version, select_comparison
from tests.fakes import SPLITS3, fake_record, harness_run

OLD, NEW = "1a2b3c4d5e6f7a8b", "9f8e7d6c5b4a3f2e"


def _record(dataset, version, seed, w1, method="knn"):
    rec = fake_record(method, "cup", seed, w1, [1.0, 2.0, 3.0], fold=("cup3",))
    return replace(rec, key=f"{dataset[:4]}{version.replace('.', '')}{method}{seed}", dataset_hash=dataset,
                   version=version, n_test=3)


def _write(folder, rec: JobRecord):
    return write_job(rec, folder / "jobs" / f"{rec.method}__{rec.split}__cup3__s{rec.seed}__{rec.key}.json")


def _two_datasets(folder, run_file=True):
    """Three knn records of dataset OLD (W1-ratio 0.150), two of NEW (0.194); the folder's
    run.toml (its last run) names NEW."""
    for seed in range(3):
        _write(folder, _record(OLD, __version__, seed, 0.150))
    for seed in range(2):
        _write(folder, _record(NEW, __version__, seed, 0.194))
    if run_file:
        (folder / "run.toml").write_text(f'seeds = 3\n\n[data]\nlab = "v2"\nhash = "{NEW}"\n')
    return folder


def test_a_folder_of_two_datasets_gives_one_comparison_and_names_the_other(tmp_path):
    sel = load_comparison(_two_datasets(tmp_path / "r"))
    assert sel.dataset_hash == NEW and sel.version == __version__
    assert [r.metrics["w1_ratio"] for r in sel.records] == [0.194, 0.194]
    assert sel.notes == [f"left out 3 records of dataset {OLD} (another dataset than this comparison's {NEW})"]
    # without a run file: the dataset with the most records
    alone = load_comparison(_two_datasets(tmp_path / "s", run_file=False))
    assert alone.dataset_hash == OLD and len(alone.records) == 3 and NEW in alone.notes[0]
    # a run's own dataset, whatever the folder holds most of
    assert {r.dataset_hash for r in select_comparison(alone.records + sel.records, NEW).records} == {NEW}


def test_the_report_and_summary_average_one_dataset_only(tmp_path):
    folder = _two_datasets(tmp_path / "r")
    ok = write_outputs(folder, job_files(folder))
    assert {r.dataset_hash for r in ok} == {NEW}
    df = pd.read_csv(folder / "summary.csv")
    w1 = df[(df.method == "knn") & (df.metric == "w1_ratio")].value
    assert set(df.dataset_hash) == {NEW} and w1.mean() == pytest.approx(0.194)
    report = (folder / "report.md").read_text()
    assert f"dataset {NEW}, pourbench {__version__}" in report
    assert f"- left out 3 records of dataset {OLD} (another dataset" in report
    assert len(job_files(folder)) == 5  # nothing removed


def test_figures_draw_one_dataset_and_note_the_other(tmp_path, monkeypatch, capsys):
    folder = _two_datasets(tmp_path / "r")
    drawn = []
    monkeypatch.setattr("pourbench.cli._eval.make_figures", lambda records, out, **kw: drawn.extend(records) or [])
    assert main(["figures", str(folder), "--out", str(tmp_path / "figs")]) == 0
    # the heatmap's knn cell: 0.194, not 0.150 and 0.194 averaged to 0.17
    assert sum(r.metrics["w1_ratio"] for r in drawn) / len(drawn) == pytest.approx(0.194)
    assert f"note: left out 3 records of dataset {OLD}" in capsys.readouterr().err


def test_records_of_a_newer_or_older_pourbench_are_left_out_with_a_note():
    records = [_record(NEW, __version__, s, 0.2) for s in range(2)] + [_record(NEW, "9.9.9", 0, 5.0)] + [
        _record(NEW, "0.5.0", s, 0.9) for s in range(2)]
    sel = select_comparison(records)
    assert sel.version == __version__ and [r.metrics["w1_ratio"] for r in sel.records] == [0.2, 0.2]
    assert sel.notes == [f"left out 1 record of pourbench 9.9.9, newer than this {__version__}: upgrade pourbench "
                         "to read them",
                         f"left out 2 records of pourbench 0.5.0 (older than the {__version__} ones, never averaged "
                         "with them)"]
    # a folder of a newer pourbench only: nothing to read, the note says why
    only = select_comparison(records[2:3])
    assert not only.records and "9.9.9, newer than this" in only.notes[0]
    assert is_newer_version("9.9.9") and not is_newer_version(__version__) and not is_newer_version("x")


def test_a_newer_schema_is_left_out_with_a_note_not_called_corrupt(tmp_path):
    folder = _two_datasets(tmp_path / "r")
    d = json.loads(_record(NEW, __version__, 7, 0.5).to_json())
    d["schema"] = 2
    p = folder / "jobs" / f"knn__cup__cup3__s7__{d['key']}.json"
    p.write_text(json.dumps(d))
    with pytest.raises(NewerRecordError, match="upgrade pourbench"):
        read_job(p)
    sel = load_comparison(folder)
    assert len(sel.records) == 2
    assert "left out 1 record of schema 2 (this pourbench reads up to schema 1): upgrade pourbench to read them" \
        in sel.notes
    assert not any("corrupt" in n for n in sel.notes)


def test_compare_a_folder_with_itself_says_so_and_exits_0(tmp_path, capsys):
    folder = _two_datasets(tmp_path / "r")
    assert main(["compare", str(folder), str(folder)]) == 0
    captured = capsys.readouterr()
    assert "note: comparing a folder with itself" in captured.err
    assert captured.err.count(f"left out 3 records of dataset {OLD}") == 1  # the folder named once
    assert "reproduces" in captured.out


def test_a_run_never_deletes_a_record_of_a_newer_schema_or_version(bench_data, tmp_path):
    out = tmp_path / "r"
    harness_run(bench_data, out, methods=["mean"], splits=SPLITS3[:1])
    (p,) = job_files(out)
    d = json.loads(p.read_text())
    first = (out / "summary.csv").read_text()
    # a resume after a version bump: the older version's record stays, named, never averaged in
    older = out / "jobs" / p.name.replace(d["key"], "0" * 16)
    older.write_text(json.dumps({**d, "version": "0.0.1", "key": "0" * 16, "metrics": {**d["metrics"], "w1_ratio": 9}}))
    rep = harness_run(bench_data, out, methods=["mean"], splits=SPLITS3[:1])
    assert len(rep.skipped) == 1 and not rep.done and older.exists() and (out / "summary.csv").read_text() == first
    assert f"left out 1 record of pourbench 0.0.1 (older than the {__version__} ones" in (out / "report.md").read_text()
    # a newer schema under the job's own name: not corrupt, not recomputed, not overwritten (force neither)
    newer_schema = json.dumps({**d, "schema": 2})
    p.write_text(newer_schema)
    for force in (False, True):
        rep = harness_run(bench_data, out, methods=["mean"], splits=SPLITS3[:1], force=force)
        assert p.read_text() == newer_schema and not rep.done and not rep.corrupt and not rep.skipped
        assert any("has schema 2" in n and "left in place" in n and "left out of this run" in n for n in rep.notes)
    assert "left out 1 record of schema 2" in (out / "report.md").read_text()
    # a newer pourbench's record under the job's name, and another of its own key beside it
    p.write_text(json.dumps({**d, "version": "9.9.9"}))
    beside = out / "jobs" / p.name.replace(d["key"], "f" * 16)
    beside.write_text(json.dumps({**d, "version": "9.9.9", "key": "f" * 16}))
    rep = harness_run(bench_data, out, methods=["mean"], splits=SPLITS3[:1])
    assert read_job(p).version == "9.9.9" and read_job(beside).version == "9.9.9" and not rep.done
    assert any("written by pourbench 9.9.9, newer than this one" in n for n in rep.notes)
    assert f"left out 2 records of pourbench 9.9.9, newer than this {__version__}" in (out / "report.md").read_text()
    assert older.exists()
