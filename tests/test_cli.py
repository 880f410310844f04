"""The command-line tool: table, JSON, and user errors (exit 2, one line, nothing on stdout)."""

import json
import math
import subprocess
import sys

import pytest

import railstoch as rs
from railstoch.cli import main
from railstoch.scenario import DEFAULT_SCENARIO_TOML


def run(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_default_table_has_units_and_one_row_per_speed(capsys):
    status, out, err = run(capsys, "analyze")
    assert status == 0 and err == ""
    assert "[N m]" in out and "[m/s]" in out
    rows = [line for line in out.splitlines() if line.strip()[:5].replace(".", "").strip().isdigit()]
    assert len(rows) == 4


def test_json_is_one_object_matching_the_library(capsys):
    status, out, err = run(capsys, "analyze", "--json", "--speeds", "10,20,30")
    assert status == 0
    data = json.loads(out)  # exactly one JSON document, nothing else on stdout
    assert [r["speed"] for r in data["results"]] == [10.0, 20.0, 30.0]
    expected = rs.analyze(rs.default_scenario(), [20.0])[0]
    row = data["results"][1]
    assert row["sigma_shaft_torque"] == expected.sigma_shaft_torque  # the same Lyapunov solve
    assert row["mean_shaft_torque"] == expected.mean_shaft_torque
    assert row["dynamic_factor"] == pytest.approx(1 + 3 * row["sigma_shaft_torque"] / row["mean_shaft_torque"])
    assert row["sigma_wheel_force"] is None  # infinite with rigid contact


def test_hertz_contact_gives_a_finite_wheel_force_in_json(capsys, tmp_path):
    path = tmp_path / "hertz.toml"
    path.write_text(DEFAULT_SCENARIO_TOML.replace("# contact_stiffness", "contact_stiffness"), encoding="utf-8")
    status, out, _ = run(capsys, "analyze", str(path), "--json", "--speeds", "20")
    assert status == 0
    value = json.loads(out)["results"][0]["sigma_wheel_force"]
    assert value is not None and math.isfinite(value) and value > 0


@pytest.mark.parametrize("argv, match", [
    (["analyze", "missing.toml"], "cannot read"),
    (["analyze", "--speeds", "0,10"], r"`speeds` must be > 0 \[m/s\]"),
    (["analyze", "--speeds", "10:5:1"], r"start <= stop"),
    (["analyze", "--speeds", "ten"], r"'a,b,c' or 'start:stop:step' \[m/s\]"),
    (["analyze", "--frobnicate"], "unrecognized arguments"),
    ([], "required"),
])
def test_user_errors_exit_2_with_one_line_and_no_stdout(capsys, argv, match):
    status, out, err = run(capsys, *argv)
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and err.startswith("railstoch: error:")
    assert __import__("re").search(match, err)


def test_unstable_scenario_is_a_user_error(capsys, tmp_path):
    path = tmp_path / "unstable.toml"
    path.write_text(DEFAULT_SCENARIO_TOML.replace("motor_torque_slope = -2000.0", "motor_torque_slope = 5.0e5"),
                    encoding="utf-8")
    status, out, err = run(capsys, "analyze", str(path))
    assert status == 2 and out == "" and "unstable" in err and "eigenvalue" in err


def test_console_script_entry_point_runs():
    # The installed module entry point, in a separate interpreter, with a user error.
    proc = subprocess.run([sys.executable, "-m", "railstoch", "analyze", "--speeds", "-1"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == "" and "Traceback" not in proc.stderr


def test_a_speed_range_runs_the_batched_engine_with_the_same_results(capsys):
    # '10:40:10' is a sweep (batched study engine), '10,20,30,40' a list (Lyapunov per speed);
    # the two routes agree to ~1e-11 (docs/studies.md), asserted at 1e-9.
    _, ranged, _ = run(capsys, "analyze", "--json", "--speeds", "10:40:10")
    _, listed, _ = run(capsys, "analyze", "--json", "--speeds", "10,20,30,40")
    for a, b in zip(json.loads(ranged)["results"], json.loads(listed)["results"]):
        assert a["speed"] == b["speed"]
        assert a["sigma_shaft_torque"] == pytest.approx(b["sigma_shaft_torque"], rel=1e-9)


def test_a_closed_pipe_ends_quietly():
    # `railstoch analyze --json | head -c 20`: the reader goes away long before the end of the
    # output (4501 speeds, ~1.4 MB, far beyond a pipe buffer), so the write itself fails.
    proc = subprocess.run(f"'{sys.executable}' -m railstoch analyze --json --speeds 5:50:0.01 | head -c 20",
                          shell=True, capture_output=True, text=True, timeout=120)
    assert proc.stdout == '{"results": [{"speed'
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr


def test_empty_speeds_and_bad_k_are_user_errors(capsys):
    for argv, match in ((["analyze", "--speeds", ""], "speeds"), (["analyze", "--k", "0"], r"`k` must be > 0 \[-\]")):
        status, out, err = run(capsys, *argv)
        assert status == 2 and out == "" and __import__("re").search(match, err)
