"""The registry of signals and results (railstoch.quantities) is the one source of their units,
and the pages that list them agree with it."""

from __future__ import annotations

import re
from pathlib import Path

import railstoch as rs
from railstoch import quantities

DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_the_signal_contract_table_of_the_concepts_page_is_the_registry():
    text = (DOCS / "concepts.md").read_text(encoding="utf-8")
    table = text.split("| signal | meaning | produced by | unit |", 1)[1].splitlines()[2:]
    documented = {}
    for line in table:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        unit = re.fullmatch(r"\[(.+)\]", cells[3]).group(1)
        for name in re.findall(r"`([^`]+)`", cells[0]):
            documented[name] = unit
    assert documented == quantities.SIGNAL_UNITS


def test_every_unit_table_is_derived_from_the_registry():
    from railstoch import simulation, study

    assert simulation.SIGNAL_UNITS is quantities.SIGNAL_UNITS
    assert study.OUTPUT_UNITS is quantities.OUTPUT_UNITS
    assert rs.RESULT_UNITS is quantities.RESULT_UNITS
    # every output of the built-in cascade but the noise (the motor-input drive's signals are no study output)
    assert set(quantities.OUTPUT_UNITS) == set(quantities.SIGNALS) - {"w"} - set(quantities.CONTROL_SIGNALS)
    # every σ of a result is named sigma_<signal> with the signal's unit
    for name, unit in quantities.RESULT_UNITS.items():
        if name.startswith("sigma_"):
            assert unit == quantities.SIGNAL_UNITS[name.removeprefix("sigma_")], name
    # the fields of SpeedResult that tables show are the registry's, in its order
    fields = [f for f in rs.SpeedResult.__dataclass_fields__ if f in quantities.RESULTS]
    assert fields == list(quantities.RESULTS)


def test_the_outputs_of_the_built_in_models_and_the_fatigue_results_carry_the_registry_units(default):
    from railstoch.fatigue import FATIGUE_UNITS

    vertical, drive = default.mechanical_models(20.0)
    outputs = {o.name: o.unit for model in (vertical, drive) for o in model.outputs}
    assert len(outputs) == 13  # 7 vertical and 6 drive outputs (railstoch.vertical / railstoch.drive)
    assert outputs == {name: quantities.SIGNAL_UNITS[name] for name in outputs}
    shared = set(FATIGUE_UNITS) & set(quantities.RESULT_UNITS)
    assert shared == {"speed", "sigma_M", "upcrossing_rate"}  # the per-speed analysis fields a fatigue row repeats
    assert all(FATIGUE_UNITS[name] == quantities.RESULT_UNITS[name] for name in shared)
