"""dosctl.paper.notebook: the notebooks' number and table helpers and the direct attack term."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dosctl import load_system
from dosctl.attacks.iid import scalar_attack_term
from dosctl.infra.tables import format_table
from dosctl.paper.notebook import direct_term, num, show, table


def test_num_fixed_decimals_without_negative_zero() -> None:
    assert num(1.23456) == "1.2346"
    assert num(-0.00001) == "0.0000"
    assert num(-0.5) == "-0.5000"
    assert num(2, 3) == "2.000"


def test_table_is_the_one_formatter() -> None:
    df = pd.DataFrame({"name": ["a", "b"], "x": [0.123456, -1e-9], "n": [1, 2]})
    assert table(df) == format_table(df.assign(x=[0.123456, 0.0]))
    assert "-0.0000" not in table(df)
    labelled = df.set_index("name")
    assert table(labelled, index=True).splitlines()[0].split()[0] == "name"
    assert table(labelled).splitlines()[0].split()[0] == "x"
    missing = pd.DataFrame({"x": [1.0, np.nan]})
    assert table(missing, na_rep="-").splitlines()[-1].strip() == "-"


def test_show_prints_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    df = pd.DataFrame({"x": [1.0, 2.5]})
    show(df, 2)
    assert capsys.readouterr().out == table(df, 2) + "\n"


@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_direct_term_is_the_attack_term(protocol: str) -> None:
    cfg = load_system()
    d, x = cfg.designs["shared"], cfg.plants["shared"].x_mean
    alphas = np.linspace(0.0, 1.0, 5)
    t = scalar_attack_term(d, protocol, x)
    np.testing.assert_allclose(direct_term(d, protocol, x, alphas), t.value(alphas), rtol=1e-9)
    assert direct_term(d, protocol, x, 0.3).shape == (1,)
