"""The store of finished fits (``ident.fit_store``): a fit with the same inputs is replayed,
bit-identical and without fitting; any other input misses; an interrupted fit stores nothing."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from mbs_pendulum.ident import fit_store
from mbs_pendulum.ident import optimizers
from mbs_pendulum.ident.fitting import fit_structure

from .test_resume_exact import Stop, problem  # noqa: F401 - the module fixture


def test_a_stored_fit_is_replayed_bit_identical_without_fitting(problem, tmp_path: Path,  # noqa: F811
                                                               monkeypatch) -> None:
    structure, runs = problem
    kw = dict(estimate_ic=False, max_iterations=6)
    with fit_store.using(tmp_path / "fits"):
        first = fit_structure(structure, runs, **kw)
        assert len(list((tmp_path / "fits").glob("*.json"))) == 1

        def no_fit(*a, **k):
            raise AssertionError("fitted again")

        monkeypatch.setitem(optimizers.OPTIMIZERS, "least_squares", no_fit)
        again = fit_structure(copy.deepcopy(structure), copy.deepcopy(runs), **kw)
    np.testing.assert_array_equal(again.fit.z, first.fit.z)
    assert again.fcr == first.fcr and again.fit.history == first.fit.history
    assert again.values == first.values
    for k in first.uncertainty:  # the post-processing is recomputed from the same point
        assert repr(again.uncertainty[k]) == repr(first.uncertainty[k])


def test_other_inputs_miss(problem, tmp_path: Path) -> None:  # noqa: F811
    structure, runs = problem
    base = fit_store.fit_key(structure=structure, runs=runs, z0=np.zeros(3), n=6)
    assert fit_store.fit_key(structure=copy.deepcopy(structure), runs=copy.deepcopy(runs), z0=np.zeros(3),
                             n=6) == base
    other_runs = copy.deepcopy(runs)
    other_runs[0].psi[5, 1] += 1e-15
    other = copy.deepcopy(structure)
    other.parameters[0].value *= 1.0 + 1e-15
    for changed in (dict(runs=other_runs), dict(structure=other), dict(z0=np.zeros(4)), dict(n=7)):
        args = dict(structure=structure, runs=runs, z0=np.zeros(3), n=6) | changed
        assert fit_store.fit_key(**args) != base, changed
    with pytest.raises(TypeError):
        fit_store.fit_key(f=object())


def test_an_interrupted_fit_stores_nothing_and_no_store_writes_nothing(problem, tmp_path: Path) -> None:  # noqa: F811
    structure, runs = problem

    def interrupt(rec: dict) -> None:
        if rec["iteration"] == 2:
            raise Stop()

    with fit_store.using(tmp_path / "fits"), pytest.raises(Stop):
        fit_structure(structure, runs, estimate_ic=False, max_iterations=6, progress=interrupt)
    assert list((tmp_path / "fits").glob("*")) == []
    assert fit_store.active() is None
    fit_structure(structure, runs, estimate_ic=False, max_iterations=2, uncertainty=False)
    assert list(tmp_path.rglob("*.json")) == []


def test_an_input_the_digest_does_not_know_is_fitted_not_stored(problem, tmp_path: Path,  # noqa: F811
                                                                monkeypatch) -> None:
    structure, runs = problem

    def unknown(**inputs):
        raise TypeError("fit_store: cannot digest a Thing")

    monkeypatch.setattr(fit_store, "fit_key", unknown)
    with fit_store.using(tmp_path / "fits"):
        res = fit_structure(structure, runs, estimate_ic=False, max_iterations=2, uncertainty=False)
    assert res.fit.iterations >= 1
    assert list((tmp_path / "fits").glob("*")) == []


def test_clear_removes_only_the_stores_files_and_replays_are_counted(problem, tmp_path: Path) -> None:  # noqa: F811
    structure, runs = problem
    fits = tmp_path / "fits"
    kw = dict(estimate_ic=False, max_iterations=2, uncertainty=False)
    with fit_store.using(fits):
        fit_structure(structure, runs, **kw)
        assert fit_store.replayed() == 0
        fit_structure(structure, runs, **kw)
        assert fit_store.replayed() == 1
    assert fit_store.replayed() == 0  # no store active
    (fits / "notes.json").write_text("{}")
    (fits / f"{'0' * 32}.json.123.tmp").write_text("")  # a write cut part way
    assert fit_store.clear(fits) == 2
    assert [p.name for p in fits.iterdir()] == ["notes.json"]
    assert fit_store.clear(tmp_path / "none") == 0
