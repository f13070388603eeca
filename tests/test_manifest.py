"""Never touch what pourbench did not write: every output folder keeps a manifest, a file
not in it is neither overwritten nor deleted (exit 2 naming it, unless --overwrite)."""

import json

import pytest

from pourbench._manifest import MANIFEST, claim, written_by_pourbench
from pourbench.eval import ForeignFileError, overwriting
from pourbench.cli import main
from pourbench.data import save


def test_claim_lists_what_it_writes_and_refuses_what_it_did_not(tmp_path):
    claim(tmp_path / "report.md")  # not there yet: pourbench's from now on
    (tmp_path / "report.md").write_text("ours")
    claim(tmp_path / "report.md")  # listed: written again without a word
    (tmp_path / "notes.md").write_text("the user's")
    with pytest.raises(ForeignFileError, match=r"notes.md exists and was not written by pourbench"):
        claim(tmp_path / "notes.md")
    with overwriting():
        claim(tmp_path / "notes.md")
    assert written_by_pourbench(tmp_path) == {"report.md", "notes.md"}
    assert json.loads((tmp_path / MANIFEST).read_text())["written_by"] == "pourbench"


@pytest.fixture(scope="module")
def data(bench_dataset, tmp_path_factory):
    return save(bench_dataset, tmp_path_factory.mktemp("d") / "d.npz")


def _run(data, out, *extra):
    return main(["run", "--methods", "mean", "--splits", "cup+container+material", "--data", str(data), "--out",
                 str(out), "--jobs", "1", "--no-tune", "--no-reference", "--quiet", *extra])


def test_a_run_stops_before_any_work_on_a_users_file_and_keeps_the_others(data, tmp_path, capsys):
    out = tmp_path / "r"
    (out / "jobs").mkdir(parents=True)
    (out / "cache").mkdir()
    (out / "jobs" / ".gitkeep").write_text("")
    (out / "cache" / ".keep").write_text("")
    (out / "report.md").write_text("# my own notes\n")
    assert _run(data, out) == 2
    err = capsys.readouterr().err
    assert f"{out / 'report.md'} exists and was not written by pourbench" in err and "--overwrite" in err
    assert (out / "report.md").read_text() == "# my own notes\n" and not list((out / "jobs").glob("*.json"))
    assert _run(data, out, "--overwrite") == 0  # told otherwise: replaced, and pourbench's from now on
    assert (out / "report.md").read_text().startswith("# pourbench report")
    assert _run(data, out) == 0  # a resume writes its own files again
    assert (out / "jobs" / ".gitkeep").exists() and (out / "cache" / ".keep").exists()
    assert {"report.md", "summary.csv", "run.toml"} <= written_by_pourbench(out)


def test_figures_never_overwrite_a_users_figure(data, tmp_path, capsys):
    out = tmp_path / "r"
    assert _run(data, out) == 0
    figs = tmp_path / "figs"
    assert main(["figures", str(out), "--out", str(figs)]) == 0
    drawn = sorted(p.name for p in figs.glob("*.png"))
    assert drawn and set(drawn) <= written_by_pourbench(figs)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / drawn[0]).write_bytes(b"my figure")
    assert main(["figures", str(out), "--out", str(mine)]) == 2
    assert (mine / drawn[0]).read_bytes() == b"my figure"
    assert drawn[0] in capsys.readouterr().err
