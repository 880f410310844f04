"""The optional [bogie] scenario section: keys and units, one-line errors, the default T0,
and no change at all to a scenario without it."""

import math
import tomllib

import pytest

import railstoch as rs
from railstoch.scenario import DEFAULT_SCENARIO_TOML

BOGIE = {"wheelsets": 2, "wheelset_spacing": 2.6, "frame_mass": 3000.0, "frame_pitch_inertia": 2500.0,
         "secondary_stiffness": 1.2e6, "secondary_damping": 3.0e4}


def with_bogie(**changes):
    data = tomllib.loads(DEFAULT_SCENARIO_TOML)
    data["bogie"] = {**BOGIE, **changes}
    return data


def test_the_bogie_section_gives_the_bogie_and_its_static_wheel_load():
    sc = rs.parse_scenario(with_bogie())
    assert sc.bogie == rs.Bogie(**BOGIE)
    v = sc.vehicle
    # T0 = ((m + m_f)/N + m_k) g: body share and frame shared by the two wheelsets
    assert sc.adhesion.static_wheel_load == pytest.approx(((v.sprung_mass + 3000.0) / 2 + v.wheelset_mass) * 9.81,
                                                          rel=1e-15)
    given = with_bogie()
    given["adhesion"]["static_wheel_load"] = 150000.0
    assert rs.parse_scenario(given).adhesion.static_wheel_load == 150000.0  # a given T0 wins


def test_without_the_bogie_section_every_figure_is_unchanged():
    # The scenario without [bogie] against one assembled field by field from its sections with
    # the single-wheelset default T0 = (m + m_k) g: the same objects and bit-identical figures.
    data = tomllib.loads(DEFAULT_SCENARIO_TOML)
    sc = rs.parse_scenario(data)
    assert sc.bogie is None
    vehicle = rs.Vehicle(**data["vehicle"])
    adhesion = rs.Adhesion(data["adhesion"]["creep_slope"], data["adhesion"]["adhesion_coefficient"],
                           vehicle.static_wheel_load)
    manual = rs.Scenario(vehicle, rs.Track(**data["track"]), rs.get_spectrum(data["irregularity"]["spectrum"]),
                         rs.Drive(**data["drive"]), adhesion, tuple(data["analysis"]["speeds"]))
    assert sc.adhesion == adhesion and sc.vehicle == vehicle
    ours, theirs = rs.analyze(sc), rs.analyze(manual)
    assert [r.as_dict() for r in ours] == [r.as_dict() for r in theirs]  # exactly equal, not approx
    bo = rs.parse_scenario(with_bogie())
    assert bo.adhesion.static_wheel_load != sc.adhesion.static_wheel_load  # the section does act


@pytest.mark.parametrize("changes, match", [
    ({"wheelsets": 5}, r"\[bogie\] `wheelsets` must be an integer from 1 to 4 \[-\], got 5"),
    ({"wheelsets": 2.5}, r"\[bogie\] `wheelsets` must be an integer from 1 to 4 \[-\], got 2.5"),
    ({"wheelset_spacing": -2.6}, r"\[bogie\] `wheelset_spacing` must be > 0 \[m\], got -2.6"),
    ({"frame_mass": 0.0}, r"\[bogie\] `frame_mass` must be > 0 \[kg\], got 0.0"),
    ({"frame_pitch_inertia": "big"}, r"\[bogie\] `frame_pitch_inertia` must be a number \[kg m²\], got 'big'"),
    ({"secondary_stiffness": True}, r"\[bogie\] `secondary_stiffness` must be a number \[N/m\], got True"),
    ({"secondary_damping": -1.0}, r"\[bogie\] `secondary_damping` must be >= 0 \[N s/m\], got -1.0"),
    ({"spacing": 2.0}, r"unknown key \[bogie\] 'spacing'; valid keys: wheelsets, wheelset_spacing"),
])
def test_bad_bogie_values_are_refused_in_one_line(changes, match):
    with pytest.raises(rs.ScenarioError, match=match) as info:
        rs.parse_scenario(with_bogie(**changes))
    assert "\n" not in str(info.value)


def test_a_missing_bogie_key_is_named_with_its_unit():
    data = with_bogie()
    del data["bogie"]["frame_pitch_inertia"]
    with pytest.raises(rs.ScenarioError, match=r"missing key \[bogie\] frame_pitch_inertia \[kg m²\]"):
        rs.parse_scenario(data)
    data["bogie"] = 3
    with pytest.raises(rs.ScenarioError, match=r"\[bogie\] must be a table"):
        rs.parse_scenario(data)


def test_a_bogie_scenario_file_round_trip(tmp_path):
    text = DEFAULT_SCENARIO_TOML + "\n[bogie]\n" + "\n".join(f"{k} = {v!r}" for k, v in BOGIE.items()) + "\n"
    path = tmp_path / "bo.toml"
    path.write_text(text, encoding="utf-8")
    sc = rs.load_scenario(path)
    assert sc.bogie.lever_arms() == (1.3, -1.3) and math.isclose(sc.bogie.wheelset_spacing, 2.6)


def test_the_single_wheelset_analysis_refuses_a_bogie_scenario():
    # With [bogie], sprung_mass is the bogie's body share and T0 the bogie's: the single-wheelset
    # model would give numbers for a vehicle that is not the one described.
    sc = rs.parse_scenario(with_bogie())
    with pytest.raises(rs.ParameterError, match=r"has a \[bogie\] section: use railstoch.analyze_bogie"):
        rs.analyze(sc, [20.0])
    assert [r.result.speed for r in rs.analyze_bogie(sc, [20.0])] == [20.0]


def test_the_study_engine_computes_a_bogie_scenarios_wheelsets():
    # evaluate and sweep must not read a [bogie] scenario as one wheelset (sprung_mass is the
    # bogie's body share): they give every wheelset's σ from the bogie model with its delays.
    sc = rs.parse_scenario(with_bogie())
    for res in (rs.evaluate(sc, {"speed": [20.0]}), rs.sweep(sc, [20.0])):
        assert "sigma_M_1" in res.columns and "sigma_M_2" in res.columns
        ref = rs.covariance(rs.bogie_system(sc, sc.bogie, 20.0, outputs=["M_1", "M_2"]),
                            delays=rs.bogie_delays(sc.bogie, 20.0))
        for name in ("M_1", "M_2"):
            assert res[f"sigma_{name}"][0] == pytest.approx(ref.std(name), rel=1e-8)  # both routes to their 1e-8
        single = rs.evaluate(sc.replace(bogie=None), {"speed": [20.0]})["sigma_M"][0]
        assert abs(res["sigma_M"][0] / single - 1) > 1e-3  # not the single-wheelset figure


def test_sensitivity_uses_the_scenarios_bogie():
    # Without `bogie=`, sensitivity() of a scenario with [bogie] is the bogie's, not one wheelset's
    # computed with the bogie's body share; the command line reads it from the file the same way.
    sc = rs.parse_scenario(with_bogie())
    res = rs.sensitivity(sc, [20.0])
    assert res.outputs == ("M_1",) and "bogie.wheelset_spacing" in res.parameters
    system = rs.bogie_system(sc, sc.bogie, 20.0, outputs=["M_1"])
    exact = rs.covariance(system, delays=rs.bogie_delays(sc.bogie, 20.0)).std("M_1")
    assert res.sigma["M_1"][0] == pytest.approx(exact, rel=1e-8)  # both routes to their 1e-8
