"""The shared inner validation: same budget for every method, training data only."""

import numpy as np
import pytest

from pourbench.data import save, split
from pourbench.eval import read_job
from pourbench.eval.harness._tuning import TUNING_BUDGET, candidates, choose, inner_fold
from tests.fakes import run_config
from pourbench.methods import available_methods, get_method


def test_every_search_space_fits_the_budget_and_names_real_accepted_parameters():
    from pourbench.methods import get_method_class

    for method in available_methods():
        cls = get_method_class(method)
        space = cls.search_space()
        assert 1 <= len(space) <= TUNING_BUDGET, method
        names = set(get_method(method).get_params())
        for cand in space:
            assert set(cand) <= names, (method, cand)
            get_method(method, **cand).validate_params()  # every candidate is a value the method accepts
        assert len({tuple(sorted(c.items())) for c in space}) == len(space)


def test_a_parameter_the_user_fixed_is_not_searched():
    assert candidates("fpca", {}) == [{"n_components": c} for c in (6, 3, 10, 15)]
    assert candidates("fpca", {"n_components": 4}) == [{}]
    # dmp's grid is n_basis x weights_fit: fixing one leaves the other's two values
    assert candidates("dmp", {"n_basis": 30}) == [{"weights_fit": "lwr"}, {"weights_fit": "lsq"}]
    assert candidates("knn", {}) == [{}]


def test_choose_ranks_both_scores_and_breaks_ties_by_w1():
    table = [{"w1_ratio": 0.5, "pour_error_pct": 10.0},   # ranks 2, 1 -> 1.5
             {"w1_ratio": 0.1, "pour_error_pct": 30.0},   # ranks 0, 2 -> 1.0
             {"w1_ratio": 0.3, "pour_error_pct": 5.0}]    # ranks 1, 0 -> 0.5
    assert choose(table) == 2
    tie = [{"w1_ratio": 0.2, "pour_error_pct": 1.0}, {"w1_ratio": 0.1, "pour_error_pct": 2.0}]
    assert choose(tie) == 1  # both mean rank 0.5: the lower W1-ratio wins
    assert choose([{"w1_ratio": np.inf, "pour_error_pct": np.inf}, {"w1_ratio": 1.0, "pour_error_pct": 50.0}]) == 1


@pytest.mark.parametrize("split_name", ["cup", "cup+container", "container+material", "cup+container+material"])
def test_inner_fold_holds_out_training_elements_only(bench_dataset, split_name):
    train, test = split(bench_dataset, split_name)
    fold = inner_fold(train, split_name)
    inner_train, inner_test = split(train, split_name, fold)
    ids = set(train.trial_ids)
    assert set(inner_train.trial_ids) <= ids and set(inner_test.trial_ids) <= ids
    assert not set(inner_test.trial_ids) & set(test.trial_ids)
    assert len(inner_test) >= 6 and len(inner_train) >= 20
    assert set(fold).isdisjoint(split(bench_dataset, split_name)[1].meta[["cup", "container", "material"]]
                                .to_numpy().ravel())


def test_the_job_records_what_was_chosen_and_refits_with_it(bench_dataset, tmp_path):
    data = save(bench_dataset, tmp_path / "d.npz")
    rep = run_config(methods=["fpca", "knn"], splits=["cup"], data=data, out_dir=tmp_path / "r",
                        progress=False, method_params={"fpca": {"n_basis": 20}})
    assert rep.ok
    recs = {r.method: r for r in (read_job(d["path"]) for d in rep.done)}
    t = recs["fpca"].extra["tuning"]
    assert t["searched"] and len(t["table"]) == TUNING_BUDGET
    assert t["chosen"] in candidates("fpca", {"n_basis": 20})
    assert recs["fpca"].extra["fitted_params"] == {**t["chosen"], "n_basis": 20}  # the user's value kept
    assert all(np.isfinite(row["w1_ratio"]) for row in t["table"])
    assert recs["knn"].extra["tuning"]["searched"] is False  # nothing to search: no validation spent


def test_select_checkpoint_scores_every_checkpoint_and_keeps_the_chosen_one(bench_dataset):
    from pourbench.eval.harness._tuning import inner_split, select_checkpoint, validation_scores

    train, _ = split(bench_dataset, "cup+container+material", ("cup3", "ctn4", "beans"))
    m = get_method("lstm", preset="smoke", epochs={"vel": 8, "stp": 4}, train_frc=False, max_trials=60,
                   progress=False)
    rec = select_checkpoint(m, train, "cup+container+material", seed=0)
    assert [r["checkpoint"] for r in rec["table"]] == m.checkpoints_
    best = choose([{k: (np.inf if r[k] is None else r[k]) for k in ("w1_ratio", "pour_error_pct")}
                   for r in rec["table"]])
    assert m.checkpoint_ == best and rec["chosen"] == m.checkpoints_[best]
    assert m.n_train_trials_ == 60 and rec["n_inner_train"] < len(train)
    # the kept model scores as the table says (the selection re-runs nothing behind the caller's back)
    _, _, inner_test = inner_split(train, "cup+container+material")
    again = validation_scores(m, None, inner_test, seed=0)
    assert again["w1_ratio"] == pytest.approx(rec["table"][best]["w1_ratio"] or np.inf)
