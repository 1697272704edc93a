"""dosctl.studies layout: one Study description, one runner, one random-plant generator."""

from __future__ import annotations

import numpy as np
import pytest

from dosctl import InputError
from dosctl import studies as st
from dosctl.model.random_systems import draw_design, draw_system, is_gated, reachable_system


def test_every_study_is_one_description_run_by_run_study() -> None:
    for study, point in (
        (st.regime_study, st.regime_point),
        (st.memory_gain_study, st.memory_gain_point),
        (st.random_plant_study, st.random_plant_sweep_point),
        (st.detection_study, st.detection_point),
    ):
        assert isinstance(study, st.Study)
        assert study.point is point
    assert st.memory_study is st.memory_gain_study
    grid = st.regime_grid(ratios=[1.0], horizons=[2], deliveries=[0.7], epsilons=[0.1])
    a = st.regime_study("serial", grid)
    b = st.run_study(st.regime_study, "serial", grid)
    assert a.equals(b)
    assert st.regime_study.summarise(a).equals(st.summarise_regimes(a))
    with pytest.raises(InputError, match="has no summary"):
        st.detection_study.summarise(a)


def test_generator_is_seeded_and_gated() -> None:
    a1, b1 = draw_system(np.random.default_rng(4), 3, 2, scale=0.7, decimals=1)
    a2, b2 = draw_system(np.random.default_rng(4), 3, 2, scale=0.7, decimals=1)
    assert np.array_equal(a1, a2) and np.array_equal(b1, b2)
    assert np.array_equal(a1, np.round(a1, 1))
    A, B, draws = reachable_system(np.random.default_rng(0), 3, 2, spectral_radius=(0.5, 1.2))
    assert is_gated(A, B) and draws >= 1
    assert 0.5 <= np.max(np.abs(np.linalg.eigvals(A))) <= 1.2
    with pytest.raises(InputError, match="in 3 draws"):
        reachable_system(np.random.default_rng(0), 2, 1, scale=0.0, max_draws=3)
    d1 = draw_design(np.random.default_rng(9), 2, 2, 3, shared=True)
    d2 = draw_design(np.random.default_rng(9), 2, 2, 3, shared=True)
    assert np.array_equal(d1.Gamma, d2.Gamma) and d1.plant.shared_channel
