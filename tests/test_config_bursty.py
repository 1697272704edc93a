"""Gilbert-Elliott channel entries of a config file: the schema, strict errors, the template."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from dosctl import Channel, ConfigError, load_system
from dosctl.infra.config import (
    CHAIN_KEYS,
    TEMPLATE_BURSTY,
    _toml_value,
    channel_entry,
    schema_rows,
    template,
)

PAPER_HEAD = template().split("[channels.shared]")[0]
TAIL = "\n[simulation]\nsteps = 5\nrealizations = 20\n"


def bursty_template() -> str:
    """The template with its commented-out bursty entry uncommented (one '# ' removed)."""
    out, on = [], False
    for line in template().splitlines():
        if line.startswith(f"# [channels.{TEMPLATE_BURSTY}]"):
            on = True
        if on and not line.startswith("# "):
            on = False
        out.append(line[2:] if on else line)
    return "\n".join(out) + "\n"


def _system(tmp_path: Path, entry: str) -> Path:
    p = tmp_path / "bursty.toml"
    p.write_text(PAPER_HEAD + "[channels.b]\n" + entry + TAIL, encoding="utf-8")
    return p


def _error(tmp_path: Path, entry: str) -> str:
    p = _system(tmp_path, entry)
    with pytest.raises(ConfigError) as exc:
        load_system(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: "), msg
    return msg


def test_template_is_unchanged_until_uncommented_then_builds_the_channel(tmp_path: Path) -> None:
    # as printed, the bursty entry is commented out: the template is the paper's system
    assert TEMPLATE_BURSTY not in tomllib.loads(template())["channels"]
    p = tmp_path / "t.toml"
    p.write_text(bursty_template(), encoding="utf-8")
    cfg = load_system(p)
    assert cfg.channels == ["shared", "independent", TEMPLATE_BURSTY]
    assert cfg.bursty == [TEMPLATE_BURSTY]
    doc = tomllib.loads(bursty_template())["channels"][TEMPLATE_BURSTY]
    expected = Channel.gilbert_elliott(
        doc["good_to_bad"], doc["bad_to_good"], doc["delivery_good"], doc["delivery_bad"],
        shared=True, inputs=2)
    assert cfg.plants[TEMPLATE_BURSTY].channel == expected
    assert cfg.chain(TEMPLATE_BURSTY) == expected.burst
    # the region is centred on the chain's stationary mean r d_G + p d_B over p + r
    p_, r_ = doc["good_to_bad"], doc["bad_to_good"]
    assert cfg.region(TEMPLATE_BURSTY).delivery == pytest.approx(r_ / (p_ + r_))
    # the IID entries are still the paper's
    assert cfg.plants["shared"].channel == Channel.shared(0.7, inputs=2)


def test_every_chain_key_is_in_the_schema_and_in_the_template() -> None:
    keys = {r["key"] for r in schema_rows() if r["table"] == "channels.NAME"}
    assert {"model", *CHAIN_KEYS} <= keys
    text = template()
    for key in ("model", *CHAIN_KEYS):
        assert f"# # {key} (" in text and f"# {key} = " in text


@pytest.mark.parametrize(
    ("entry", "shared", "args"),
    [
        ('model = "gilbert-elliott"\ngood_to_bad = 0.2\nbad_to_good = 0.6\nepsilon = 0.1\n',
         True, (0.2, 0.6, 1.0, 0.0)),
        ('model = "gilbert-elliott"\ngood_to_bad = [0.2, 0.1]\nbad_to_good = 0.6\n'
         'delivery_good = [0.9, 1.0]\ndelivery_bad = 0.1\nepsilon = [0.1, 0.05]\n',
         False, ([0.2, 0.1], 0.6, [0.9, 1.0], 0.1)),
    ],
)
def test_entry_builds_channel_gilbert_elliott_and_round_trips(
    tmp_path: Path, entry: str, shared: bool, args: tuple
) -> None:
    cfg = load_system(_system(tmp_path, entry))
    ch = cfg.plants["b"].channel
    assert ch == Channel.gilbert_elliott(*args, shared=shared, inputs=2)
    # the design's nominal means are the chain's stationary means
    np.testing.assert_allclose(cfg.plants["b"].delivery, ch.nominal)
    # round trip: the recorded entry, written back as TOML, loads as the same channel
    rec = cfg.entry("b")
    assert rec == channel_entry(ch, cfg.epsilon["b"])
    text = "".join(f"{k} = {_toml_value(v)}\n" for k, v in rec.items())
    back = load_system(_system(tmp_path, text))
    assert back.plants["b"].channel == ch
    np.testing.assert_array_equal(np.atleast_1d(back.epsilon["b"]),
                                  np.atleast_1d(cfg.epsilon["b"]))


def test_iid_entry_records_its_delivery(tmp_path: Path) -> None:
    cfg = load_system(_system(tmp_path, 'model = "bernoulli"\ndelivery = [0.7, 0.5]\n'
                                        'epsilon = 0.1\n'))
    assert cfg.entry("b") == {"delivery": [0.7, 0.5], "epsilon": 0.1}
    assert cfg.bursty == [] and cfg.chain("b") is None


GE = 'model = "gilbert-elliott"\n'


@pytest.mark.parametrize(
    ("entry", "patterns"),
    [
        # the model key
        ('model = "gilbert_elliott"\ngood_to_bad = 0.2\nbad_to_good = 0.6\nepsilon = 0.1\n',
         ["channels.b.model must be", 'did you mean "gilbert-elliott"']),
        ("model = 1\ndelivery = 0.7\nepsilon = 0.1\n",
         ["channels.b.model must be a string", "an integer (1)"]),
        # keys of the other model
        ("delivery = 0.7\ngood_to_bad = 0.2\nepsilon = 0.1\n",
         ["channels.b.good_to_bad is a key of a Gilbert-Elliott channel",
          'model = "gilbert-elliott"']),
        (GE + "delivery = 0.7\ngood_to_bad = 0.2\nbad_to_good = 0.6\nepsilon = 0.1\n",
         ["channels.b.delivery is not a key of a Gilbert-Elliott channel", "stationary mean"]),
        # missing and unknown keys
        (GE + "good_to_bad = 0.2\nepsilon = 0.1\n",
         ["missing key 'bad_to_good' in [channels.b]"]),
        (GE + "good_to_bad = 0.2\nbad_to_good = 0.6\n", ["missing key 'epsilon'"]),
        (GE + "good_to_bad = 0.2\nbad_to_gd = 0.6\nepsilon = 0.1\n",
         ["unknown key 'channels.b.bad_to_gd'", "did you mean 'channels.b.bad_to_good'"]),
        (GE + "good_to_bad = 0.2\nbad_to_good = 0.6\nepsilon = 0.1\nmean = 0.7\n",
         ["unknown key 'channels.b.mean'"]),
        # types
        (GE + 'good_to_bad = "0.2"\nbad_to_good = 0.6\nepsilon = 0.1\n',
         ["channels.b.good_to_bad must be a number or a list", 'a string ("0.2")']),
        (GE + "good_to_bad = true\nbad_to_good = 0.6\nepsilon = 0.1\n",
         ["channels.b.good_to_bad must be a number", "a boolean (true)"]),
        (GE + "good_to_bad = 0.2\nbad_to_good = [0.6, true]\nepsilon = 0.1\n",
         ["channels.b.bad_to_good must be", "entry 2 is a boolean"]),
        (GE + "good_to_bad = 0.2\nbad_to_good = 0.6\ndelivery_bad = nan\nepsilon = 0.1\n",
         ["channels.b.delivery_bad", "finite"]),
        # ranges
        (GE + "good_to_bad = 1.5\nbad_to_good = 0.6\nepsilon = 0.1\n",
         ["channels.b.good_to_bad must be a probability in [0, 1]; found 1.5"]),
        (GE + "good_to_bad = [0.2, -0.1]\nbad_to_good = 0.6\nepsilon = 0.1\n",
         ["channels.b.good_to_bad must be a probability", "entry 2 = -0.1"]),
        (GE + "good_to_bad = 0.2\nbad_to_good = 0.6\ndelivery_good = 2\nepsilon = 0.1\n",
         ["channels.b.delivery_good must be a probability"]),
        (GE + "good_to_bad = 0.0\nbad_to_good = 0.0\nepsilon = 0.1\n",
         ["channels.b.good_to_bad + bad_to_good must be > 0"]),
        (GE + "good_to_bad = 0.2\nbad_to_good = 0.6\nepsilon = -0.1\n",
         ["channels.b.epsilon"]),
        # lengths
        (GE + "good_to_bad = [0.2, 0.1, 0.3]\nbad_to_good = 0.6\nepsilon = 0.1\n",
         ["channels.b.good_to_bad must be a number (one shared chain) or a list of m = 2",
          "found 3 numbers"]),
        (GE + "good_to_bad = 0.2\nbad_to_good = 0.6\ndelivery_bad = [0.1]\nepsilon = 0.1\n",
         ["channels.b.delivery_bad", "m = 2", "found 1 numbers"]),
        (GE + "good_to_bad = 0.2\nbad_to_good = 0.6\nepsilon = [0.1, 0.1]\n",
         ["channels.b.epsilon"]),
    ],
)
def test_bad_entries_name_the_key(tmp_path: Path, entry: str, patterns: list[str]) -> None:
    msg = _error(tmp_path, entry)
    for pattern in patterns:
        assert pattern in msg, msg


def test_a_bursty_entry_is_never_the_papers_channel(tmp_path: Path) -> None:
    from dosctl.paper.section7 import paper_channels

    p = tmp_path / "t.toml"
    p.write_text(bursty_template(), encoding="utf-8")
    cfg = load_system(p)
    # the template's bursty entry has the paper's A, B, mean delivery 0.7 and epsilon 0.1
    assert cfg.region(TEMPLATE_BURSTY).delivery == 0.7 and cfg.epsilon[TEMPLATE_BURSTY] == 0.1
    assert paper_channels(cfg) == {"shared": "shared", "independent": "independent"}
