import numpy as np
import pandas as pd
import pytest

from pourbench.data import PourDataError, load, save, write_csv_dir, write_raw_dir, split


def test_npz_roundtrip_is_exact(small_dataset, tmp_path):
    p = save(small_dataset, tmp_path / "d.npz")
    back = load(p)
    for a in ("theta", "force", "lengths", "context"):
        assert np.array_equal(getattr(back, a), getattr(small_dataset, a))
    pd.testing.assert_frame_equal(back.meta, small_dataset.meta, check_dtype=False)
    assert back.content_hash() == small_dataset.content_hash()


def test_npy_import_derives_lengths_and_identities(small_dataset, tmp_path):
    np.save(tmp_path / "d.npy", small_dataset.as_array())
    back = load(tmp_path / "d.npy")
    assert np.array_equal(back.lengths, small_dataset.lengths)
    assert np.allclose(back.theta, small_dataset.theta)
    assert back.meta.cup.nunique() == 6 and back.meta.container.nunique() == 10
    assert back.meta.material.nunique() == 3
    train, test = split(back, "cup")
    assert len(test) > 0 and len(train) > 0


def test_csv_dir_import(small_dataset, tmp_path):
    sub = small_dataset.subset(np.arange(12))
    write_csv_dir(sub, tmp_path / "csv")
    back = load(tmp_path / "csv")
    order = np.argsort(sub.trial_ids)
    assert back.trial_ids == sorted(sub.trial_ids)
    assert np.allclose(back.theta, sub.theta[order][:, : back.t_max])
    assert list(back.meta.material) == list(sub.meta.material.iloc[order])


def test_raw_dir_roundtrip(small_lab, tmp_path):
    ds, raws = small_lab
    write_raw_dir(raws[:3], tmp_path / "raw")
    back = load(tmp_path / "raw")
    assert np.allclose(back.theta, ds.theta[:3, : back.t_max], atol=1e-4)
    assert np.allclose(back.context, ds.context[:3], rtol=1e-4)


def _bad_npy(small_dataset, tmp_path, mutate):
    arr = small_dataset.as_array()[:5].copy()
    mutate(arr)
    p = tmp_path / "bad.npy"
    np.save(p, arr)
    return p


@pytest.mark.parametrize("mutate,field,trial", [
    (lambda a: a.__setitem__((2, 3, 0), np.nan), "theta", "trial_0002"),
    (lambda a: a.__setitem__((1, 4, 1), np.inf), "force", "trial_0001"),
    (lambda a: a.__setitem__((3, 5, 8), 999.0), "h_ctn", "trial_0003"),
    (lambda a: a.__setitem__((0, slice(None), slice(None)), 0.0), "length", "trial_0000"),
])
def test_bad_npy_names_file_trial_field(small_dataset, tmp_path, mutate, field, trial):
    p = _bad_npy(small_dataset, tmp_path, mutate)
    with pytest.raises(PourDataError) as err:
        load(p)
    msg = str(err.value)
    assert str(p) in msg and trial in msg and field in msg


def test_wrong_number_of_columns(tmp_path):
    np.save(tmp_path / "x.npy", np.ones((2, 5, 9)))
    with pytest.raises(PourDataError, match="shape"):
        load(tmp_path / "x.npy")


def test_bad_csv_missing_column_and_nan(small_dataset, tmp_path):
    write_csv_dir(small_dataset.subset(np.arange(3)), tmp_path / "c")
    f = sorted((tmp_path / "c").glob("T*.csv"))[1]
    df = pd.read_csv(f)
    df.drop(columns=["rho"]).to_csv(f, index=False)
    with pytest.raises(PourDataError) as err:
        load(tmp_path / "c")
    assert f.stem in str(err.value) and "'rho'" in str(err.value)
    df.loc[2, "theta"] = np.nan
    df.to_csv(f, index=False)
    with pytest.raises(PourDataError, match="theta"):
        load(tmp_path / "c")


def test_bad_lengths_in_npz(small_dataset, tmp_path):
    p = save(small_dataset.subset(np.arange(4)), tmp_path / "d.npz")
    z = dict(np.load(p))
    z["lengths"] = z["lengths"].copy()
    z["lengths"][2] = z["theta"].shape[1] + 5
    np.savez(tmp_path / "bad.npz", **z)
    with pytest.raises(PourDataError, match="exceeds"):
        load(tmp_path / "bad.npz")
    z["lengths"][2] = 0
    np.savez(tmp_path / "bad.npz", **z)
    with pytest.raises(PourDataError, match="positive"):
        load(tmp_path / "bad.npz")


def test_ingest_of_bad_raw_writes_nothing(small_lab, tmp_path):
    from pourbench.cli import main

    ds, raws = small_lab
    write_raw_dir(raws[:2], tmp_path / "raw")
    f = tmp_path / "raw" / "ft" / f"{raws[1].trial_id}.csv"
    df = pd.read_csv(f)
    df.loc[10, "fz"] = np.nan
    df.to_csv(f, index=False)
    out = tmp_path / "out.npz"
    assert main(["data", "ingest", str(tmp_path / "raw"), "--out", str(out)]) == 2
    assert not out.exists() and not list(tmp_path.glob(".out*"))


def test_padding_modes(small_dataset):
    ds = small_dataset.subset(np.arange(5))
    z = ds.padded("theta", "zero")
    last = ds.padded("theta", "last")
    i = int(np.argmin(ds.lengths))
    L = ds.lengths[i]
    assert np.all(z[i, L:] == 0) and np.all(last[i, L:] == ds.theta[i, L - 1])
    before = ds.theta.copy()
    ds.padded("theta", "last")
    assert np.array_equal(before, ds.theta)
