"""The CLI's defaults are the library's: one home for each default, the CLI tested against it.

A flag's default is written in the parser (argparse needs it for ``--help``); each one
that stands for a library parameter must equal that parameter's default, so that
``ddff identify`` with no flag and ``ddff.fit_modal(frf)`` do the same thing.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect

import pytest
import tomllib

import ddff
from ddff import paper
from ddff.cli import _parser
from ddff.config import TEMPLATE, parse_config


def _defaults(command: str) -> dict[str, object]:
    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    return {a.dest: a.default for a in sub.choices[command]._actions}


def _signature_default(func, name):
    return inspect.signature(func).parameters[name].default


_SETTINGS = {f.name: f.default for f in dataclasses.fields(ddff.ExperimentSettings)}

PAIRS = [
    # (command, flag's dest, the library default it stands for)
    ("reproduce", "order", _SETTINGS["order"]),
    ("reproduce", "seed", _SETTINGS["seed"]),
    ("reproduce", "basis", _SETTINGS["basis"]),
    ("identify", "n_iter", _signature_default(ddff.fit_modal, "n_iter")),
    ("identify", "weights", _signature_default(ddff.fit_modal, "weights")),
    ("identify", "min_contribution", _signature_default(ddff.fit_modal, "min_contribution")),
    ("identify", "max_damping", _signature_default(ddff.fit_modal, "max_damping")),
    ("identify", "residues", _signature_default(ddff.fit_modal, "residues")),
    ("measure-frf", "periods", _signature_default(ddff.measure_frf, "n_periods")),
    ("measure-frf", "rms_v", _signature_default(ddff.multisine, "rms_v")),
    ("measure-frf", "resolution_hz", _signature_default(ddff.multisine, "resolution_hz")),
    ("measure-frf", "f_min_hz", _signature_default(ddff.multisine, "f_min_hz")),
    ("measure-frf", "f_max_hz", _signature_default(ddff.multisine, "f_max_hz")),
]


@pytest.mark.parametrize(("command", "dest", "library"), PAIRS, ids=[f"{c} {d}" for c, d, _ in PAIRS])
def test_flag_default_is_the_library_default(command, dest, library):
    assert _defaults(command)[dest] == library


def test_the_paper_order_and_conditions_have_one_home():
    """N = 7 and C1-C3: ddff.paper's, in the experiment's settings and in the init template."""
    assert _SETTINGS["order"] == paper.FIR_ORDER
    assert tuple(_SETTINGS["conditions"]) == tuple(paper.CONDITIONS_TABLE1)
    cfg = parse_config(tomllib.loads(TEMPLATE))
    assert cfg.order == paper.FIR_ORDER
    assert tuple(cfg.conditions) == tuple(paper.CONDITIONS_TABLE1)


def test_the_template_safe_design_is_the_experiment_default():
    """ddff init's [actuator] and [design] limits are what ddff reproduce designs with."""
    sd = parse_config(tomllib.loads(TEMPLATE)).safe_design
    assert sd["method"] == ("safe" if _SETTINGS["safe"] else "paper")
    assert sd["max_order"] == _SETTINGS["max_order"]
    assert sd["actuator"]["u_limit_v"] == _SETTINGS["u_limit_v"]
    assert sd["actuator"]["u_aff_limit_v"] == _SETTINGS["u_aff_limit_v"]


def test_the_template_sweep_spread_is_the_default_spread():
    """ddff init's [sweep] table is SWEEP_DEFAULTS, what a config without [sweep] gets."""
    from ddff.config import SWEEP_DEFAULTS

    doc = tomllib.loads(TEMPLATE)
    assert doc["sweep"] == SWEEP_DEFAULTS
    del doc["sweep"]
    assert parse_config(doc).sweep == SWEEP_DEFAULTS
