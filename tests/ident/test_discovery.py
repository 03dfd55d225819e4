"""Discovery's sparse regression (``mbs_pendulum.ident.discovery``) on clean data: nothing is
proposed (false-discovery check over seeds), and every dictionary term is listed with why."""

from __future__ import annotations

import numpy as np
import pytest

from analytic import integrate
from mbs_pendulum.config import load_config
from mbs_pendulum.ident.discovery import dictionary_terms, discover
from mbs_pendulum.ident.parameters import ModelStructure
from mbs_pendulum.ident.problem import RunData


def free_runs(model, seed: int, n_runs: int = 2, duration_s: float = 30.0, rate_hz: float = 200.0,
              noise_rad: float = 2e-4) -> list[RunData]:
    """Free (unforced) runs of the model from large random angles, white angle noise."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n_runs):
        t = np.arange(0.0, duration_s, 1.0 / rate_hz)
        x0 = np.concatenate([rng.uniform(-2.5, 2.5, 3), np.zeros(3)])
        psi = integrate(model, x0, t, rtol=1e-10, atol=1e-12).psi + rng.normal(0.0, noise_rad, (t.size, 3))
        out.append(RunData(f"free{k}", t, psi, None, x0, "free"))
    return out


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_clean_data_propose_nothing(seed: int) -> None:
    cfg = load_config("c1")
    structure = ModelStructure.from_model(cfg.model, True, None)
    res = discover(structure, structure.values(), free_runs(cfg.model, seed))
    assert res.proposals == [], [c.expression() for c in res.proposals]
    assert len(res.candidates) == len(dictionary_terms(3)) == 42
    assert all(c.reason for c in res.candidates)
    doc = res.to_json()
    assert {"expression", "inclusion", "explained_share", "proposed", "reason"} <= set(doc["candidates"][0])
