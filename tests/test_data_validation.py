"""Inputs checked as a lab checks its data: every malformed or impossible input is a
PourDataError naming file, trial, row and field; the limits can be widened; valid data
reads exactly as before the checks existed."""

import json
import shutil
from dataclasses import FrozenInstanceError

import numpy as np
import pandas as pd
import pytest

from pourbench.cli import main
from pourbench.data import (DEFAULT_LIMITS, HELD_TAIL_STEPS, MIN_TRAIN_TRIALS, SPLITS, DataLimits, PourDataError,
                            PourDataset, check_limits, data_notes, default_fold, fill_identities, load,
                            parse_limit_items, read_raw_dir, save, split, training_notes, write_csv_dir,
                            write_raw_dir)
from pourbench.eval.card._outliers import outlier_stats
from pourbench.lab import simulate_lab

TRIAL = "T0001"  # the trial most cases corrupt
FT, TRACKER = f"ft/{TRIAL}.csv", f"tracker/{TRIAL}.csv"
FIRST_POUR_ROW = 1002  # header, then 500 'empty' and 500 'initial' rows
# content hashes of the sources below, computed with the readers as they were before
# any of these checks existed: the checks must leave valid data bit for bit alone
# the same on every x86-64 CPU with AVX2 and FMA: the lab's and the readers' transcendental
# functions are the C library's (pourbench._libm), not numpy's SIMD kernels, which differ in
# the last bit on AVX-512 CPUs (tests/test_cpu_independence.py holds the source to that;
# docs/lab.md, "Reproducibility across CPUs")
LAB_HASH = "dee3dc2fde409559"
READ_HASHES = {"raw": "db10cc5277bff798", "npz": LAB_HASH, "npy": "83e90dbe43afca44", "csv": "f121d21e26e64fc1"}


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    """One small lab (8 trials) in every format, written once; cases corrupt copies."""
    ds, raws = simulate_lab(n_trials=4, seed=0, keep_raw=True)
    root = tmp_path_factory.mktemp("sources")
    write_raw_dir(raws, root / "raw")
    save(ds, root / "npz.npz")
    np.save(root / "npy.npy", ds.as_array())
    write_csv_dir(ds, root / "csv")
    return ds, {"raw": root / "raw", "npz": root / "npz.npz", "npy": root / "npy.npy", "csv": root / "csv"}


def _copy(sources, kind, tmp_path):
    src = sources[1][kind]
    dst = tmp_path / src.name
    (shutil.copytree if src.is_dir() else shutil.copy)(src, dst)
    return dst


# -- corrupting files ------------------------------------------------------------------

def _edit_row(path, row, fn):
    """Replace spreadsheet row ``row`` (header = 1) of a CSV file by ``fn(line)``."""
    lines = path.read_text().splitlines(keepends=True)
    lines[row - 1] = fn(lines[row - 1])
    path.write_text("".join(lines))


def _cell(path, row, column, value):
    k = path.read_text().partition("\n")[0].split(",").index(column)
    _edit_row(path, row, lambda line: ",".join(value if j == k else v
                                               for j, v in enumerate(line.rstrip("\n").split(","))) + "\n")


def _keep_lines(path, keep):
    path.write_text("".join(line for line in path.read_text().splitlines(keepends=True) if keep(line)))


def _drop_column(path, column):
    lines = [line.rstrip("\n").split(",") for line in path.read_text().splitlines()]
    k = lines[0].index(column)
    path.write_text("".join(",".join(v for j, v in enumerate(f) if j != k) + "\n" for f in lines))


def _write(path, text):
    path.write_text(text)


def _truncate(path):
    """Cut the last line mid-row; returns its row number."""
    text = path.read_text()
    path.write_text(text[:-20])
    return {"last": text.count("\n")}


def _npz(path, **changes):
    """Rewrite an .npz with ``changes``: name -> new array, function of the old, or None (drop)."""
    arrays = dict(np.load(path))
    for key, change in changes.items():
        if change is None:
            arrays.pop(key)
        else:
            arrays[key] = change(arrays[key].copy()) if callable(change) else change
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _put(index, value):
    def put(a):
        a[index] = value
        return a
    return put


def _npy(path, change):
    np.save(path, change(np.load(path)))


def _same_t(path, row):
    """Give ``row`` the timestamp of the row before it."""
    previous = path.read_text().splitlines()[row - 2].split(",")[0]
    _cell(path, row, "t", previous)


def _swap_t(path, row):
    lines = path.read_text().splitlines()
    a, b = lines[row - 1].split(",")[0], lines[row].split(",")[0]
    _cell(path, row, "t", b)
    _cell(path, row + 1, "t", a)


def _count_zero_padding(path):
    """Set every trial's length to T_max, as if zero padding were data; returns the first
    shortened trial's id and true length."""
    lengths = np.load(path)["lengths"]
    i = int(np.flatnonzero(lengths < lengths.max())[0])
    _npz(path, lengths=np.full_like(lengths, lengths.max()))
    return {"trial": f"T{i:04d}", "n": int(lengths[i])}


def _static_features_through_padding(path):
    """Copy each trial's static features over its zero padding: the .npy reader then takes
    every trial to be T_max long."""
    arr = np.load(path)
    lengths = np.any(arr[:, :, 2:] != 0, axis=2).sum(axis=1)
    i = int(np.flatnonzero(lengths < arr.shape[1])[0])
    arr[:, :, 2:] = arr[:, :1, 2:]
    np.save(path, arr)
    return {"trial": f"trial_{i:04d}", "n": int(lengths[i])}


def _append_zero_rows(path, k=3):
    """Append ``k`` rows with theta and force 0 (the static features as before); returns
    the trial's true length."""
    lines = path.read_text().splitlines()
    last = lines[-1].split(",")
    path.write_text("\n".join(lines + [",".join(["0", "0"] + last[2:])] * k) + "\n")
    return {"n": len(lines) - 1}


R = "raw"
# kind, corruption of the copied source, fragments the message must hold, through the CLI too
CASES = [
    # unparseable, wrong shape, empty, truncated
    pytest.param(R, lambda d: _edit_row(d / FT, 17, lambda s: s.rstrip("\n") + ",5\n"),
                 [FT, f"trial {TRIAL}", "row 17:", "9 fields where the header has 8"], True,
                 id="ft-row-too-many-fields"),
    pytest.param(R, lambda d: _edit_row(d / TRACKER, 2, lambda s: s.rstrip("\n") + ",5\n"),
                 [TRACKER, "row 2:", "8 fields where the header has 7"], False, id="tracker-first-row-too-wide"),
    pytest.param(R, lambda d: _drop_column(d / TRACKER, "roll"),
                 [TRACKER, f"trial {TRIAL}", "field 'roll'", "missing column"], True, id="tracker-column-missing"),
    pytest.param(R, lambda d: _edit_row(d / TRACKER, 40, lambda s: ",".join(s.split(",")[:4]) + "\n"),
                 [TRACKER, "row 40", "field 'yaw'", "4 fields where the header has 7"], False, id="tracker-short-row"),
    pytest.param(R, lambda d: _write(d / FT, ""), [FT, f"trial {TRIAL}", "empty file (0 bytes)"], True,
                 id="ft-empty-file"),
    pytest.param(R, lambda d: _write(d / TRACKER, "t,x,y,z,yaw,pitch,roll\n"),
                 [TRACKER, f"trial {TRIAL}", "no data rows"], False, id="tracker-header-only"),
    pytest.param(R, lambda d: _truncate(d / FT), [FT, f"trial {TRIAL}", "row {last}", "truncated"], True,
                 id="ft-truncated"),
    pytest.param(R, lambda d: (d / TRACKER).unlink(), [TRACKER, "file not found"], False, id="tracker-missing"),
    pytest.param(R, lambda d: _write(d / "trials.csv", ""), ["trials.csv", "empty file"], False,
                 id="trials-empty-file"),
    # bad cells
    pytest.param(R, lambda d: _cell(d / TRACKER, 17, "pitch", "abc"),
                 [TRACKER, f"trial {TRIAL}", "row 17", "field 'pitch'", "not a number: 'abc'"], True,
                 id="tracker-text-in-number"),
    pytest.param(R, lambda d: _cell(d / "trials.csv", 4, "d_cup", "seventy"),
                 ["trials.csv", "trial T0002", "row 4", "field 'd_cup'", "'seventy'"], True,
                 id="trials-text-in-number"),
    pytest.param(R, lambda d: _cell(d / TRACKER, 30, "roll", ""),
                 [TRACKER, "row 30", "field 'roll'", "empty cell"], False, id="tracker-empty-cell"),
    pytest.param(R, lambda d: _cell(d / FT, 300, "fz", "inf"),
                 [FT, "row 300", "field 'fz'", "non-finite value 'inf'"], False, id="ft-inf"),
    pytest.param(R, lambda d: _cell(d / "trials.csv", 3, "trial_id", "T0002"),
                 ["trials.csv", "row 4", "field 'trial_id'", "duplicate trial id 'T0002' (rows 3 and 4)"], False,
                 id="trials-duplicate-id"),
    # segments and clocks
    pytest.param(R, lambda d: _keep_lines(d / FT, lambda s: ",final," not in s),
                 [FT, f"trial {TRIAL}", "field 'segment'", "'final' is missing"], True, id="ft-segment-missing"),
    pytest.param(R, lambda d: _cell(d / FT, 40, "segment", "emtpy"),
                 [FT, "row 40", "field 'segment'", "unknown segment 'emtpy'"], False, id="ft-segment-unknown"),
    pytest.param(R, lambda d: _same_t(d / TRACKER, 18),
                 [TRACKER, f"trial {TRIAL}", "field 't'", "duplicate timestamp t=", "at rows 17 and 18"], True,
                 id="tracker-duplicate-timestamp"),
    pytest.param(R, lambda d: _swap_t(d / FT, 1200),
                 [FT, "row 1201", "field 't'", "timestamps must increase", "at row 1200 is followed by"], False,
                 id="ft-timestamps-reversed"),
    pytest.param(R, lambda d: _cell(d / FT, FIRST_POUR_ROW, "t", "0.0007"),
                 [FT, f"row {FIRST_POUR_ROW}", "field 't'", "off the pour's 1 kHz grid"], False, id="ft-pour-off-grid"),
    # impossible values
    pytest.param(R, lambda d: _cell(d / TRACKER, 17, "pitch", "1e6"),
                 [TRACKER, f"trial {TRIAL}", "row 17", "field 'pitch'", "1e+06 deg", "tracker_angle_deg = [-360, 360]"],
                 True, id="tracker-pitch-1e6"),
    pytest.param(R, lambda d: _cell(d / TRACKER, 30, "roll", "200"),
                 [TRACKER, "row 30", "field 'theta'", "theta_deg = [-30, 180]"], False, id="tracker-tilt-impossible"),
    pytest.param(R, lambda d: _cell(d / FT, 300, "fz", "5000"),
                 [FT, "row 300", "field 'fz'", "5000 N", "ft_force_n"], False, id="ft-force-beyond-sensor"),
    pytest.param(R, lambda d: _cell(d / "trials.csv", 3, "rho", "-1"),
                 ["trials.csv", f"trial {TRIAL}", "row 3", "field 'rho'", "-1 is outside the limit rho"], False,
                 id="trials-negative-density"),
    pytest.param("npz", lambda p: _npz(p, theta=_put((2, 5), 1e6)),
                 ["npz.npz", "trial T0002", "field 'theta'", "1e+06 deg at step 5", "theta_deg"], True,
                 id="npz-theta-1e6"),
    pytest.param("npz", lambda p: _npz(p, theta=_put((1, 7), 400.0)),
                 ["trial T0001", "field 'theta'", "400 deg"], False, id="npz-theta-400"),
    pytest.param("npz", lambda p: _npz(p, force=_put((0, 3), 80.0)),
                 ["trial T0000", "field 'force'", "force_lbf"], False, id="npz-force-80-lbf"),
    pytest.param("npz", lambda p: _npz(p, context=_put((3, 4), 0.0)),
                 ["trial T0003", "field 'h_cup'", "h_cup_mm"], False, id="npz-zero-cup-height"),
    pytest.param("npz", lambda p: _npz(p, context=_put((2, 1), -0.2)),
                 ["trial T0002", "field 'f_empty'", "f_empty_lbf"], False, id="npz-negative-level"),
    pytest.param("npz", lambda p: _npz(p, format_version=np.array(99)),
                 ["npz.npz", "field 'format_version'", "unknown format_version 99"], True, id="npz-format-99"),
    pytest.param("npz", lambda p: _npz(p, theta=lambda a: a.astype(str)),
                 ["field 'theta'", "strings", "expected numbers"], False, id="npz-theta-strings"),
    pytest.param("npz", lambda p: _npz(p, context=np.array([[1, "a"]], dtype=object)),
                 ["field 'context'", "object dtype"], False, id="npz-context-objects"),
    pytest.param("npz", lambda p: _npz(p, dt=None), ["field 'dt'", "missing array"], False, id="npz-dt-missing"),
    pytest.param("npy", lambda p: _npy(p, lambda a: a.astype(str)), ["npy.npy", "strings"], False, id="npy-strings"),
    pytest.param("npy", lambda p: _npy(p, _put((1, 3, 0), 500.0)),
                 ["trial trial_0001", "field 'theta'", "500 deg at step 3"], True, id="npy-theta-500"),
    pytest.param("npy", lambda p: _write(p, "theta,force\n1,2\n"), ["not an .npy file"], False, id="npy-not-npy"),
    pytest.param("csv", lambda d: _cell(d / "T0002.csv", 9, "theta", "high"),
                 ["T0002.csv", "trial T0002", "row 9", "field 'theta'", "not a number: 'high'"], True,
                 id="csv-text-in-number"),
    pytest.param("csv", lambda d: _truncate(d / "T0002.csv"), ["T0002.csv", "row {last}", "truncated"], False,
                 id="csv-truncated"),
    pytest.param("csv", lambda d: _edit_row(d / "T0002.csv", 5, lambda s: s.rstrip("\n") + ",1\n"),
                 ["T0002.csv", "row 5:", "11 fields where the header has 10"], False, id="csv-row-too-many-fields"),
    pytest.param("csv", lambda d: _write(d / "T0002.csv", ""), ["T0002.csv", "empty file (0 bytes)"], False,
                 id="csv-empty-file"),
    pytest.param("csv", lambda d: _cell(d / "T0002.csv", 9, "d_cup", "71.0"),
                 ["T0002.csv", "row 9", "field 'd_cup'", "static feature changes"], False, id="csv-static-changes"),
    pytest.param("csv", lambda d: _edit_row(d / "trials.csv", 3, lambda s: s.rstrip("\n") + ",x,y\n"),
                 ["trials.csv", f"trial {TRIAL}", "row 3:", "fields where the header has"], False,
                 id="csv-trials-too-many-fields"),
    # what no recording looks like
    pytest.param("npz", lambda p: _npz(p, lengths=_put(1, 2)),
                 ["npz.npz", "trial T0001", "field 'lengths'",
                  "2 steps (0.0333 s) is outside the limit length_steps = [10, inf] steps",
                  "if your rig really records such values, widen it (--limit length_steps=LO,HI)"], True,
                 id="npz-trial-of-2-steps"),
    pytest.param("npz", _count_zero_padding,
                 ["npz.npz", "trial {trial}", "field 'lengths'", "the samples past its first {n} ",
                  "are 0 in both theta and force, the padding's value: padding counted as data, so its length must be "
                  "{n}"], True, id="npz-lengths-count-zero-padding"),
    pytest.param("npz", lambda p: _npz(p, theta=_put(1, 0.0), force=_put(1, 0.0)),
                 ["npz.npz", "trial T0001", "field 'lengths'", "samples are 0 in both theta and force", "no recording"],
                 False, id="npz-trial-all-zero"),
    pytest.param("npz", lambda p: _npz(p, lengths=_put(2, 10_000)),
                 ["npz.npz", "trial T0002", "field 'length'", "length 10000 exceeds the array's"], False,
                 id="npz-length-past-t-max"),
    pytest.param("npy", _static_features_through_padding,
                 ["npy.npy", "trial {trial}", "field 'lengths'", "padding counted as data, so its length must be {n}",
                  "an .npy trial ends where its static features end: set them to 0 from step {n}"], False,
                 id="npy-static-features-through-padding"),
    pytest.param("csv", lambda d: _append_zero_rows(d / "T0002.csv"),
                 ["csv", "trial T0002", "field 'lengths'", "so its length must be {n} (drop the file's trailing rows"],
                 False, id="csv-trailing-zero-rows"),
]


@pytest.mark.parametrize("kind,corrupt,fragments,cli", CASES)
def test_bad_input_is_named(sources, tmp_path, capsys, kind, corrupt, fragments, cli):
    path = _copy(sources, kind, tmp_path)
    values = corrupt(path) or {}
    expected = [f.format(**values) for f in fragments]
    with pytest.raises(PourDataError) as err:
        load(path)
    msg = str(err.value)
    assert "\n" not in msg
    for fragment in expected:
        assert fragment in msg, f"{fragment!r} not in {msg!r}"
    if not cli:
        return
    out = tmp_path / "out" / ("d.npz" if kind == R else "card.json")
    out.parent.mkdir()
    argv = ["data", "ingest", str(path), "--out", str(out)] if kind == R else \
        ["data", "describe", str(path), "--json", str(out)]
    capsys.readouterr()
    assert main(argv) == 2
    err_lines = capsys.readouterr().err.splitlines()
    assert len(err_lines) == 1 and err_lines[0].startswith("pourbench: error: ")
    assert err_lines[0] == f"pourbench: error: {msg}"
    assert not list(out.parent.iterdir())  # neither the output nor a temporary of it


# -- limits ------------------------------------------------------------------------------

def test_a_wider_limit_admits_an_unusual_rig(sources, tmp_path, capsys):
    path = _copy(sources, "npz", tmp_path)
    _npz(path, theta=_put((2, 5), 200.0))
    with pytest.raises(PourDataError, match="200 deg at step 5 is outside the limit theta_deg"):
        load(path)
    assert main(["data", "describe", str(path)]) == 2
    assert "theta_deg" in capsys.readouterr().err
    card = tmp_path / "card.json"
    assert main(["data", "describe", str(path), "--limit", "theta_deg=-30,270", "--json", str(card)]) == 0
    text = capsys.readouterr().out
    # within the widened limit, the card still points at the trial that tilts beyond the others
    flagged = json.loads(card.read_text())["outliers"]["items"]
    assert [(d["trial"], d["field"]) for d in flagged] == [("T0002", "peak_deg")]
    assert "outliers" in text and "T0002" in text and "peak_deg" in text
    wide = parse_limit_items(["theta_deg=-30,270"])
    ds = load(path, limits=wide)
    # the widened dataset stays usable: subsets and views re-validate without the limits
    assert len(ds.subset([1, 2])) == 2 and len(ds.recorded()) == len(ds)
    with pytest.raises(PourDataError, match="theta_deg"):
        check_limits(ds)
    check_limits(ds, wide)


def test_raw_limits_widen_on_the_ingest_command(sources, tmp_path):
    path = _copy(sources, "raw", tmp_path)
    _cell(path / TRACKER, 17, "yaw", "400")
    out = tmp_path / "d.npz"
    assert main(["data", "ingest", str(path), "--out", str(out)]) == 2 and not out.exists()
    assert main(["data", "ingest", str(path), "--out", str(out), "--limit", "tracker_angle_deg=-720,720"]) == 0
    assert len(load(out)) == len(sources[0])


def test_limits_none_skips_only_the_range_checks(sources, tmp_path):
    raw = _copy(sources, "raw", tmp_path)
    _cell(raw / TRACKER, 17, "pitch", "1e6")
    with pytest.raises(PourDataError, match="tracker_angle_deg"):
        read_raw_dir(raw)
    assert len(read_raw_dir(raw, limits=None)) == len(sources[0])
    npz = _copy(sources, "npz", tmp_path)
    _npz(npz, theta=_put((2, 5), 1e6))
    assert load(npz, limits=None).theta[2, 5] == 1e6
    _npz(npz, theta=lambda a: a.astype(str))
    with pytest.raises(PourDataError, match="strings"):
        load(npz, limits=None)


def test_limits_from_a_mapping_and_from_command_line_items():
    limits = DataLimits.from_mapping({"theta_deg": [-90, 270], "rho": (0, float("inf"))})
    assert limits.theta_deg == (-90.0, 270.0) and limits.rho == (0.0, float("inf"))
    assert limits.force_lbf == DEFAULT_LIMITS.force_lbf
    assert parse_limit_items(["theta_deg=-90,270", "rho=0,inf"]) == limits
    assert parse_limit_items([]) == DEFAULT_LIMITS
    with pytest.raises(FrozenInstanceError):
        limits.theta_deg = (0, 1)
    with pytest.raises(PourDataError) as err:
        DataLimits.from_mapping({"theta": [0, 1]})
    assert "'theta'" in str(err.value) and all(name in str(err.value) for name in DataLimits.names())


def test_a_wider_length_limit_admits_a_short_trial(sources, tmp_path):
    path = _copy(sources, "npz", tmp_path)
    _npz(path, lengths=_put(1, 3))
    with pytest.raises(PourDataError, match=r"trial T0001, field 'lengths': 3 steps .* length_steps = \[10, inf\]"):
        load(path)
    ds = load(path, limits=parse_limit_items(["length_steps=2,inf"]))
    assert ds.lengths[1] == 3 and len(ds) == len(sources[0])
    assert load(path, limits=DataLimits(length_steps=(3, float("inf")))).lengths[1] == 3
    with pytest.raises(PourDataError, match="length_steps"):
        load(path, limits=DataLimits.from_mapping({"length_steps": (4, float("inf"))}))
    with pytest.raises(PourDataError, match="length_steps"):
        check_limits(ds)
    # the recorded samples past the shortened length are still there: a note, not an error
    assert "trial T0001: theta varies past its length 3, which padding never does" in " ".join(data_notes(ds))


@pytest.mark.parametrize("item", ["theta_deg", "theta_deg=1", "theta_deg=a,b", "theta_deg=1,2,3", "theta_deg=5,1",
                                  "theta_deg=nan,1", "thet=1,2"])
def test_bad_limit_items_are_refused(item):
    with pytest.raises(PourDataError):
        parse_limit_items([item])


# -- valid data unchanged -----------------------------------------------------------------

def test_valid_data_reads_bit_for_bit_as_before(sources, tmp_path):
    ds, paths = sources
    assert ds.content_hash() == LAB_HASH, "the lab itself changed: recompute READ_HASHES with the old readers"
    got = {kind: load(path).content_hash() for kind, path in paths.items()}
    assert got == READ_HASHES
    out = tmp_path / "ingested.npz"
    assert main(["data", "ingest", str(paths["raw"]), "--out", str(out)]) == 0
    assert load(out).content_hash() == READ_HASHES["raw"]


def test_gzipped_streams_read_the_same_and_name_their_rows(sources, tmp_path):
    import gzip

    raw = _copy(sources, "raw", tmp_path)
    for f in list((raw / "ft").glob("*.csv")) + [raw / TRACKER]:
        f.with_suffix(".csv.gz").write_bytes(gzip.compress(f.read_bytes()))
        f.unlink()
    assert load(raw).content_hash() == READ_HASHES["raw"]
    gz = raw / f"{TRACKER}.gz"
    text = gzip.decompress(gz.read_bytes()).decode().splitlines(keepends=True)
    text[16] = text[16].rstrip("\n") + ",9\n"  # row 17 one field too wide
    gz.write_bytes(gzip.compress("".join(text).encode()))
    with pytest.raises(PourDataError, match=r"tracker/T0001.csv.gz, trial T0001, row 17: 8 fields"):
        load(raw)
    gz.write_bytes(gz.read_bytes()[:-30])  # cut mid-stream
    with pytest.raises(PourDataError, match="tracker/T0001.csv.gz, trial T0001: cannot be read"):
        load(raw)


# -- the card's outliers --------------------------------------------------------------------

def _pours(n=40, seed=0):
    rng = np.random.default_rng(seed)
    lengths = rng.integers(200, 400, n)
    peaks = rng.uniform(80, 120, n)
    theta = np.zeros((n, lengths.max()))
    force = np.zeros_like(theta)
    for i, (L, p) in enumerate(zip(lengths, peaks)):
        theta[i, :L] = p * np.sin(np.linspace(0, np.pi, L))
        force[i, :L] = np.linspace(1.2, 0.5, L)
    context = np.column_stack([rng.uniform(1.1, 1.3, n), rng.uniform(0.28, 0.32, n), rng.uniform(0.4, 0.6, n),
                               rng.choice([60.0, 70, 80, 90], n), rng.choice([80.0, 100, 120], n),
                               rng.choice([100.0, 120], n), rng.choice([110.0, 130], n),
                               rng.choice([0.54, 0.72, 1.0], n)])
    meta = fill_identities(pd.DataFrame({"trial_id": [f"P{i:03d}" for i in range(n)]}), context)
    return theta, force, lengths, context, meta


def test_outliers_name_the_odd_trial_and_field():
    theta, force, lengths, context, meta = _pours()
    clean = PourDataset(theta, force, lengths, context, meta)
    assert outlier_stats(clean)["items"] == []
    context = context.copy()
    context[7, 3] = 700.0  # a cup diameter typed in tenths of a mm
    theta = theta.copy()
    theta[12, 50] = 179.5  # pinned at the limit
    odd = PourDataset(theta, force, lengths, context, meta)
    flags = {(d["trial"], d["field"]): d for d in outlier_stats(odd)["items"]}
    assert ("P007", "d_cup") in flags and flags["P007", "d_cup"]["z"] > 6
    assert "upper edge of theta_deg" in flags["P012", "theta"]["reason"]
    assert set(flags) <= {("P007", "d_cup"), ("P012", "theta"), ("P012", "peak_deg")}
    # an edge is relative to the limits the data was loaded with
    wide = DataLimits.from_mapping({"theta_deg": (-90, 270)})
    assert ("P012", "theta") not in {(d["trial"], d["field"]) for d in outlier_stats(odd, wide)["items"]}


# -- notes: what the data cannot tell the methods --------------------------------------------

def test_the_lab_draw_loads_and_gets_no_notes(default_dataset, tmp_path):
    ds = default_dataset
    assert ds.lengths.min() >= DEFAULT_LIMITS.length_steps[0]
    assert load(save(ds, tmp_path / "lab.npz")).content_hash() == ds.content_hash()
    assert data_notes(ds) == []
    for name in SPLITS:
        fold = default_fold(name, ds)
        assert training_notes(split(ds, name, fold)[0], name, fold) == []


def test_a_constant_context_column_is_noted():
    theta, force, lengths, context, meta = _pours()
    assert data_notes(PourDataset(theta, force, lengths, context, meta)) == []
    context = context.copy()
    context[:, 7] = 1.0  # one material only
    assert data_notes(PourDataset(theta, force, lengths, context, meta)) == [
        "context column 'rho' is constant (1) over all 40 trials: methods cannot learn its effect"]


def test_a_pour_ending_at_0_deg_is_no_padding(tmp_path):
    theta, force, lengths, context, meta = _pours()
    theta[np.arange(len(lengths)), lengths - 1] = 0.0  # upright again, exactly
    ds = load(save(PourDataset(theta, force, lengths, context, meta), tmp_path / "d.npz"))
    assert data_notes(ds) == []


def test_last_value_padding_counted_as_data_is_noted():
    theta, force, lengths, context, meta = _pours()
    ds = PourDataset(theta, force, lengths, context, meta)
    t_max = ds.t_max
    full = PourDataset(ds.padded("theta", "last"), ds.padded("force", "last"), np.full(len(ds), t_max), context, meta)
    notes = data_notes(full)
    i = int(np.flatnonzero(lengths < t_max)[0])
    assert notes[0] == (f"all 40 trials are {t_max} steps long: a lab's pours differ in duration; if the trials are "
                        "padded to one length, lengths counts the padding")
    assert notes[1].startswith(f"trial P{i:03d}: its last {t_max - lengths[i]} of {t_max} samples repeat its sample "
                               f"at step {lengths[i] - 1} exactly in both theta and force")
    held = np.sum(t_max - lengths >= HELD_TAIL_STEPS)  # a shorter run of repeats is no note
    assert f"its length is {lengths[i]}; likewise {held - 1} more trials (P" in notes[1]
    assert len(notes) == 2


def test_few_training_trials_are_noted():
    ds = PourDataset(*_pours())
    train, _ = split(ds, "cup", ("cup1",))
    assert len(train) >= MIN_TRAIN_TRIALS == 20
    assert training_notes(train, "cup", ("cup1",)) == []
    few = train.subset(np.arange(12))
    assert training_notes(few, "cup", ("cup1",)) == [
        "cup fold cup1 trains on 12 trials, fewer than 20: its scores say more about the few trials than about the "
        "methods"]
    assert training_notes(few, "cup+material", ("cup1", "mat2"), min_train=13)[0].startswith(
        "cup+material fold cup1+mat2 trains on 12 trials, fewer than 13")
    assert training_notes(few, "cup", ("cup1",), min_train=12) == []
