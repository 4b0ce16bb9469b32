"""`workbench import-trajectory`: time histories (a simulator's export, video tracking) as tracked
observations. The reference data are the model's own simulation of a case's [truth], written in
foreign column names and units: the importer must give back exactly what was simulated. About 10 s.
"""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from workbench.cases.case import load_case
from workbench.cli import main
from workbench.measured.import_trajectory import at_rest
from workbench.physics.model import CaseModel

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "experiments" / "cases" / "front-to-rear-tracked.toml"
FT = 0.3048


def _simulated(t_end: float, rate: float = 10.0):
    """The case's [truth] simulated (Gim) at `rate` Hz from the impact to t_end: {vehicle: (K, 4)}
    of t s, x m, y m, yaw rad; and the simulated rest positions and times."""
    case = load_case(CASE)
    model = CaseModel(case, "gim")
    x = np.array([[case.truth[n] for n in model.param_names]])
    times = np.round(np.arange(0.0, t_end + 1e-9, 1.0 / rate), 10)
    out = model.simulate(x, times)
    return ({v: np.column_stack([times, out.samples[0, i, :, 0], out.samples[0, i, :, 1], out.samples[0, i, :, 2]])
             for i, v in enumerate(case.vehicle_ids)}, out.rest[0], out.t_rest[0])


def _export(path: Path, sims: dict, impact_time_s: float = 2.0):
    """Write the samples as a foreign export: columns car,time,X,Y,heading in ms, ft, ft, rad, the
    impact at 2 s on the data's clock, with one pre-impact row per car."""
    lines = ["time,car,X,Y,heading"]
    r = (lambda v: repr(float(v)))     # full precision
    for vid, s in sims.items():
        lines.append(f"{r((impact_time_s - 0.5) * 1000)},{vid},{r(s[0, 1] / FT - 10)},{r(s[0, 2] / FT)},{r(s[0, 3])}")
        for t, x, y, yaw in s:
            lines.append(f"{r((t + impact_time_s) * 1000)},{vid},{r(x / FT)},{r(y / FT)},{r(yaw)}")
    path.write_text("\n".join(lines) + "\n")


ARGS = ["--columns", "t=time,vehicle=car,x=X,y=Y,yaw=heading", "--units", "t=ms,x=ft,y=ft,yaw=rad",
        "--impact-time", "2.0"]


def test_round_trip_gives_back_the_simulated_trajectory(tmp_path, capsys):
    """Round trip: a case's simulated trajectory (to 12 s: both cars stop before, at the simulated
    t_rest), exported in ms/ft/rad under other column names, imported: the new case's tracked
    observations equal the simulation (to the trajectory file's rounding, 1e-6 m and 1e-5 deg),
    the pre-impact rows are dropped, and each car, stopped for over a second, gets its last sample
    as a rest position, which equals the simulated rest position (to the same rounding), and which is
    not also a tracked sample (one measurement counted once: session 34's probe found it twice)."""
    sims, rest, t_rest = _simulated(12.0)
    assert (t_rest < 12.0 - 1.0).all()                    # the data end more than a second after rest
    data = tmp_path / "export.csv"
    _export(data, sims)
    out = tmp_path / "imported.toml"
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *ARGS]) == 0
    cap = capsys.readouterr()
    printed = cap.out
    assert "dropped 2 samples before the impact" in printed and printed.count("at rest at the end") == 2
    assert "warning" not in cap.err                     # the data start where the case has the cars
    case = load_case(out)
    tr = case.observations.trajectory
    for i, (vid, s) in enumerate(sims.items()):
        k = tr.vehicle == vid
        s = s[:-1]                                       # the last sample is the rest position below
        assert np.allclose(tr.t[k], s[:, 0], atol=1e-9)
        assert np.allclose(tr.x[k], s[:, 1], atol=1.5e-6) and np.allclose(tr.y[k], s[:, 2], atol=1.5e-6)
        assert np.allclose(np.degrees(tr.yaw[k]), np.degrees(s[:, 3]), atol=1.5e-5)
        r = next(r for r in case.observations.rest if r.vehicle == vid)
        assert math.hypot(r.x - rest[i, 0], r.y - rest[i, 1]) < 1e-5
        assert math.degrees(abs(r.yaw - rest[i, 2])) < 1e-4
    assert np.allclose(tr.sigma_xy, 0.10) and case.parameters == load_case(CASE).parameters


def test_a_moving_last_sample_is_not_a_rest_position(tmp_path, capsys):
    """Data that end 1.0 s after the impact, while both cars still move (the simulation's t_rest is
    1.3 and 1.5 s), read with a rest window of 0.5 s (so that the record is long enough to tell and
    the decision is the speed's): the new case has no rest position for either car (the case's
    surveyed rest positions of the imported cars are replaced by what the data say), and the last
    samples are tracked observations at 1.0 s. The rule itself: a record that stops for the last second is at rest, one
    that creeps at 0.2 m/s, or is shorter than a second, is not."""
    sims, _, t_rest = _simulated(1.0)
    assert (t_rest > 1.2).all()
    data = tmp_path / "short.csv"
    _export(data, sims)
    out = tmp_path / "short.toml"
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *ARGS,
                 "--rest-window", "0.5"]) == 0
    cap = capsys.readouterr()
    assert cap.out.count("still moving at the end of its data: no rest position") == 2
    # the surveyed rest positions the template had are dropped, and the user is told which (session 26:
    # they vanished without a word)
    for vid in sims:
        assert f"the case's rest position of {vid} " in cap.err and "is not carried over" in cap.err, cap.err
    case = load_case(out)
    assert case.observations.rest == ()
    tr = case.observations.trajectory
    for vid in sims:
        assert tr.t[tr.vehicle == vid].max() == pytest.approx(1.0)
    t = np.arange(0.0, 3.01, 0.1)
    stopped = np.column_stack([t, np.minimum(t, 1.5) * 5.0, 0 * t, 0 * t])
    creeping = np.column_stack([t, 5.0 + 0.2 * t, 0 * t, 0 * t])
    assert at_rest(stopped) and not at_rest(creeping) and not at_rest(stopped[-5:])


def test_bad_rows_exit_2_naming_line_and_column(tmp_path, capsys):
    """A cell that is not a number, an unknown vehicle and a time that goes backwards: exit 2, one
    message each naming the file, the line and the column; a missing column or unknown unit names
    the option; nothing is written."""
    sims, _, _ = _simulated(1.0)
    data = tmp_path / "bad.csv"
    _export(data, sims)
    lines = data.read_text().splitlines()

    def set_cell(i, col, value):      # lines[i] is line i + 1 of the file; columns time,car,X,Y,heading
        cells = lines[i].split(",")
        cells[col] = value
        lines[i] = ",".join(cells)

    set_cell(3, 2, "12z")
    set_cell(5, 1, "C")
    set_cell(7, 0, "0.0")
    data.write_text("\n".join(lines) + "\n")
    out = tmp_path / "bad.toml"
    code = main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *ARGS])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "bad.csv: line 4: column 'X': '12z' is not a number" in err
    assert "line 6: column 'car': no vehicle of the case has id 'C'" in err
    assert "line 8: column 'time': time 0.0 is not after the previous sample of vehicle A" in err
    code = main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), "--units", "x=furlong"])
    assert code == 2 and "--units" in capsys.readouterr().err
    code = main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out)])
    assert code == 2 and "no column for" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "bad.trajectory.csv").exists()


def test_a_record_too_short_to_tell_a_stop_says_so(tmp_path, capsys):
    """Data that end 0.2 s after the impact (3 samples a car, over 0.2 s, under the 1 s rest
    window): no rest position, and the summary says the record is too short to tell (it said
    "still moving", which the data do not show either)."""
    sims, _, _ = _simulated(0.2)
    data = tmp_path / "brief.csv"
    _export(data, sims)
    out = tmp_path / "brief.toml"
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *ARGS]) == 0
    printed = capsys.readouterr().out
    assert printed.count("too short a record to tell whether it stopped: no rest position") == 2, printed
    assert load_case(out).observations.rest == ()


def test_a_sample_the_car_cannot_reach_exits_2(tmp_path, capsys):
    """One sample of car A 1000 ft off its path (at 10 Hz: 300 m in 0.1 s, 3000 m/s), and one of
    car B's headings turned by pi (180 deg in 0.1 s, over the physical yaw-rate limit of 20 rad/s
    = 115 deg per 0.1 s plus 6 sigma of noise, 17 deg): exit 2 naming each line and the columns,
    nothing written. The samples after each bad one are compared with the last good one, so
    each error is reported once."""
    sims, _, _ = _simulated(1.0)
    data = tmp_path / "jumps.csv"
    _export(data, sims)
    lines = data.read_text().splitlines()
    a = [i for i, l in enumerate(lines) if ",A," in l][5]
    b = [i for i, l in enumerate(lines) if ",B," in l][6]
    cells = lines[a].split(",")
    cells[2] = repr(float(cells[2]) + 1000.0)
    lines[a] = ",".join(cells)
    cells = lines[b].split(",")
    cells[4] = repr(float(cells[4]) + math.pi)
    lines[b] = ",".join(cells)
    data.write_text("\n".join(lines) + "\n")
    out = tmp_path / "jumps.toml"
    code = main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *ARGS])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    # 304.8 m off its path, plus what the car moved in that 0.1 s; pi minus what it turned
    assert re.search(rf"line {a + 1}: columns 'X', 'Y', 'heading': the car moves 30[4-9]\.\d m in 0\.1 s", err), err
    assert re.search(rf"line {b + 1}: columns 'X', 'Y', 'heading': the heading turns 1[78]\d\.\d deg in 0\.1 s", err), err
    assert err.count("the car moves") == 1 and err.count("the heading turns") == 1
    assert not out.exists()


def test_data_that_do_not_start_where_the_case_has_the_cars_warn(tmp_path, capsys):
    """The export's positions are in feet; read as metres (--units x=m,y=m), B's first sample
    (4.35 m from the origin at the impact, in the case) lies at 4.35 / 0.3048 = 14.3 m, 9.9 m
    from where the case has it, beyond the 2 m allowed: a warning naming B and --units, exit 0
    (the case's impact position is itself an estimate; the import stays the user's call)."""
    sims, _, _ = _simulated(1.0)
    data = tmp_path / "frame.csv"
    _export(data, sims)
    out = tmp_path / "frame.toml"
    args = [a if a != "t=ms,x=ft,y=ft,yaw=rad" else "t=ms,x=m,y=m,yaw=rad" for a in ARGS]
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *args]) == 0
    err = capsys.readouterr().err
    assert "workbench import-trajectory: warning: B: its first sample after the impact (t = 0 s)" in err, err
    assert "check --units" in err


def test_data_no_car_can_reach_from_the_case_are_exit_2(tmp_path, capsys):
    """Every sample 100 m further along x (another origin): B's first sample, at t = 0, lies 100 m
    from where the case has it, beyond the loader's allowance (500 km/h x 0 s + 6 sqrt(2) sigma
    0.85 m + 10 m for the case's own estimate): the case made would not load, so the import is
    exit 2 naming the data file and the remedy, nothing written (it was exit 1, "a bug")."""
    sims, _, _ = _simulated(1.0)
    for s in sims.values():
        s[:, 1] += 100.0
    data = tmp_path / "origin.csv"
    _export(data, sims)
    out = tmp_path / "origin.toml"
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *ARGS]) == 2
    err = capsys.readouterr().err
    assert f"{data}: the case made from it does not load:" in err and "check --units" in err, err
    assert "Traceback" not in err and not out.exists()


def test_an_existing_case_file_is_not_replaced_without_force(tmp_path, capsys):
    """docs/interface.md ("Outputs, paths and locks"): import-trajectory, like synth and import-table,
    never replaces an existing case file without --force. The file's bytes are the reference: a
    refused run leaves them as they were (exit 2 naming --out), --force replaces them."""
    sims, _, _ = _simulated(3.0)
    data = tmp_path / "export.csv"
    _export(data, sims)
    out = tmp_path / "mine.toml"
    out.write_text("# a case file the user wrote\n")
    code = main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *ARGS])
    err = capsys.readouterr().err
    assert code == 2 and "--force" in err, err
    assert out.read_text() == "# a case file the user wrote\n"
    assert not (tmp_path / "mine.trajectory.csv").exists()
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *ARGS, "--force"]) == 0
    assert load_case(out).observations.trajectory is not None


def test_rest_is_told_from_noisy_tracking():
    """Tracking noise of 3 cm at 10 Hz makes a parked car's sample-to-sample speed about
    sqrt(2) 0.03 / 0.1 = 0.42 m/s, four times the 0.1 m/s rest threshold, so a test on those
    speeds never finds rest in real data. The slope over the 1 s window has a standard error of
    about 0.03 / sqrt(sum (t - t_mean)^2) = 0.029 m/s (11 samples), so over 200 noisy records
    (seeded) a parked car is found at rest in at least 99 % of them (the threshold is 3.4
    standard errors of the 2-D speed away; the chance of a miss is well under 1 %), and a car
    creeping at 0.3 m/s (10 standard errors above the threshold) in none."""

    parked, creeping = _rest_counts(np.random.default_rng(7), 200, sigma=0.03, speed=0.3)
    assert parked >= 198 and creeping == 0


def _rest_counts(rng, n: int, sigma: float, speed: float) -> tuple[int, int]:
    """Of n seeded 3-s tracks at 10 Hz with Gaussian noise sigma (m, both axes, the import told that sigma):
    how many a parked car's and a car moving at ``speed`` (m/s) end at rest by import_trajectory.at_rest."""
    t = np.round(np.arange(0.0, 3.0001, 0.1), 10)
    parked = moving = 0
    for _ in range(n):
        noise = rng.normal(0.0, sigma, (2, len(t)))
        parked += at_rest(np.column_stack([t, 5.0 + noise[0], 2.0 + noise[1], np.zeros_like(t)]), sigma_xy=sigma)
        moving += at_rest(np.column_stack([t, 5.0 + speed * t + noise[0], 2.0 + noise[1], np.zeros_like(t)]),
                          sigma_xy=sigma)
    return parked, moving


def test_the_rest_rules_speed_limit_scales_with_the_samples_noise(tmp_path, capsys):
    """Session 40's probe: at the importer's default 10 cm of noise and 10 Hz a parked car read as at rest in
    45 % of draws (the fixed 0.1 m/s is 3 standard errors of its slope only near 3 cm), and its surveyed rest
    position was dropped. The limit is 3 sigma / sqrt(sum (t - mean t)^2) where that is more than --rest-speed:
    0.286 m/s at 10 cm over 11 samples (sum 1.1 s^2). A parked car's 2-D slope exceeds it with probability
    exp(-9/2) = 1.1 % (a Rayleigh tail), so over 400 seeded records at least 97 % are at rest (the expected
    98.9 % less 4 binomial sd); a car rolling at 1 m/s (10 standard errors) never is. And 1-Hz data (two samples in
    the default 1-s window) is said as too few samples in the window, naming --rest-window, not as "still moving"
    beside a warning saying "too short"."""
    from workbench.measured.import_trajectory import speed_limit

    rng = np.random.default_rng(11)
    t = np.round(np.arange(0.0, 3.0001, 0.1), 10)
    last = t[t >= t[-1] - 1.0 - 1e-9]
    assert speed_limit(np.column_stack([t, t, t, t]), 0.10) == pytest.approx(
        3 * 0.10 / math.sqrt(((last - last.mean()) ** 2).sum()))
    assert speed_limit(np.column_stack([t, t, t, t]), 0.03) == 0.1     # 0.086 < --rest-speed: the option's
    parked, rolling = _rest_counts(rng, 400, sigma=0.10, speed=1.0)
    assert parked >= 388 and rolling == 0, (parked, rolling)
    data = tmp_path / "onehz.csv"     # a slide of 3 s, then standing for 6 s, one sample a second
    data.write_text("t,x,y,yaw\n" + "".join(f"{k},{min(k, 3) * 4.0},0,0\n" for k in range(0, 10)))
    assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--vehicle", "A",
                 "--out", str(tmp_path / "onehz.toml")]) == 0
    out = capsys.readouterr().out
    assert "fewer than 3 samples in the last --rest-window" in out and "still moving" not in out, out
    assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--vehicle", "A", "--rest-window", "3",
                 "--out", str(tmp_path / "onehz3.toml")]) == 0
    assert "at rest at the end of its data" in capsys.readouterr().out
    # a rest told at a limit above --rest-speed is said with the limit (the review of this change: at 1 m of noise
    # a car rolling at 2 m/s read as at rest); at --sigma-xy 0.03 the limit is --rest-speed's and nothing is said
    noisy = tmp_path / "parked.csv"
    e = np.random.default_rng(3).normal(0.0, 0.10, (2, 31))
    noisy.write_text("t,x,y,yaw\n" + "".join(f"{0.1 * k:.1f},{4.0 + e[0, k]},{e[1, k]},0\n" for k in range(31)))
    # (0.1: the limit 0.29 m/s said in the summary, no warning: slowing at 0.1 g a car at 0.29 m/s goes 4 cm, under
    # the 10 cm sigma; 0.5: 1.4 m/s, 1.0 m more, over the 0.5 m sigma: warned; 0.03: --rest-speed's, nothing said)
    for sigma, limit, warned in (("0.1", "0.29", False), ("0.5", "1.4", True), ("0.03", None, False)):
        main(["import-trajectory", str(noisy), "--case", str(SLIDE), "--vehicle", "A", "--sigma-xy", sigma,
              "--force", "--out", str(tmp_path / "parked.toml")])
        cap = capsys.readouterr()
        assert "at rest at the end of its data" in cap.out, cap.out
        assert (limit is not None and f"(speed under {limit} m/s, the rest test's limit" in cap.out) == \
            (limit is not None), (sigma, cap.out)
        assert (f"which cannot tell a car moving at under {limit} m/s" in cap.err) == warned, (sigma, cap.err)


@pytest.mark.parametrize("what,args,needle", [
    ("a quantity mapped twice (the later one won)", ["--columns", "t=time,t=time,vehicle=car,x=X,y=Y,yaw=heading",
                                                      "--units", "t=ms,x=ft,y=ft,yaw=rad"],
     "--columns: 't' is given twice"),
    ("one column read as x and y (the path became a diagonal)", ["--columns", "t=time,vehicle=car,x=X,y=X,yaw=heading",
                                                                 "--units", "t=ms,x=ft,y=ft,yaw=rad"],
     "--columns: column 'X' would be read as both x and y"),
    ("a unit given twice", ["--columns", "t=time,vehicle=car,x=X,y=Y,yaw=heading", "--units",
                            "t=ms,x=ft,x=m,y=ft,yaw=rad"], "--units: 'x' is given twice ('ft' and 'm')"),
    ("x in feet, y left in metres (the README's own example, session 27: y 3.28 x off, exit 0)",
     ["--columns", "t=time,vehicle=car,x=X,y=Y,yaw=heading", "--units", "t=ms,x=ft,yaw=rad"],
     "--units: x in ft but y in m: the positions of one frame share a unit; give both (x=ft,y=ft)"),
    ("a NaN impact time (it read as 'no samples after the impact')", ARGS[:4] + ["--impact-time", "nan"],
     "--impact-time: must be a time in the data's clock"),
    ("an impact time of 1e300 (every sample at one time: 'times must increase', session 26)",
     ARGS[:4] + ["--impact-time", "1e300"], "--impact-time: must be a time in the data's clock within +-1e+10 s"),
    ("--vehicle on a file with a vehicle column (B's rows read as A's, session 26)",
     ARGS + ["--vehicle", "A"], "--vehicle: the file has a 'car' column: --vehicle is for a file of one vehicle"),
])
def test_contradictory_mappings_exit_2(what, args, needle, tmp_path, capsys):
    """Option values that contradict themselves: each ran (exit 0, or a misleading message) before;
    now exit 2 naming the option, and no file written."""
    sims, _, _ = _simulated(1.0)
    data = tmp_path / "export.csv"
    _export(data, sims)
    out = tmp_path / "new.toml"
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err, err
    assert not out.exists() and not (tmp_path / "new.trajectory.csv").exists()


@pytest.mark.parametrize("units,late_s,needle", [
    ("t=s,x=ft,y=ft,yaw=rad", 0.0, "; if the time column is in milliseconds, give --units t=ms; else raise "
                                   "simulation.t_max in the case"),
    ("t=ms,x=ft,y=ft,yaw=rad", 40.0, "where the simulation ends; raise simulation.t_max in the case"),
])
def test_samples_past_t_max_exit_2_before_anything_is_written(units, late_s, needle, tmp_path, capsys):
    """A time column in ms read as s (`--units t=ms` forgotten: the samples 100 "s" apart, the last
    3,000 s after the impact), or a record that runs past the case's simulation.t_max (a parked
    car's samples 40 s on): the case would not load (its tracked times outside the simulated
    span), and the importer failed with exit 1 when it loaded what it had written. Now exit 2
    naming the file and the time column, with the likelier fix first (milliseconds where the
    samples are a second or more apart read as seconds), and nothing written."""
    sims, _, _ = _simulated(1.0)
    sims = {v: np.vstack([s, s[-1:] + [late_s, 0.0, 0.0, 0.0]]) if late_s else s for v, s in sims.items()}
    data = tmp_path / "late.csv"
    _export(data, sims)
    out = tmp_path / "late.toml"
    code = main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *ARGS[:2],
                 "--units", units, *ARGS[4:]])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err, err
    assert "late.csv: column 'time'" in err and "past the case's simulation.t_max" in err and needle in err, err
    assert not out.exists() and not out.with_name("late.trajectory.csv").exists()


def test_sigma_and_point_columns_the_importer_does_not_read_are_named(tmp_path, capsys):
    """Probe (session 26): a time history in the case format itself (vehicle,t,x,y,yaw_deg,sigma_xy,
    sigma_yaw_deg) imported without a word about its own sigmas: every sample got the default
    0.1 m and 2 deg. Now a warning names the columns not read and the sigmas given instead."""
    data = tmp_path / "own.csv"
    data.write_bytes((CASE.parent / "front-to-rear-tracked.trajectory.csv").read_bytes())
    assert data.read_text().startswith("vehicle,t,x,y,yaw_deg,sigma_xy,sigma_yaw_deg")
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(tmp_path / "new.toml"),
                 "--columns", "yaw=yaw_deg", "--sigma-xy", "0.05"]) == 0
    err = capsys.readouterr().err
    assert ("the data's column(s) sigma_xy, sigma_yaw_deg are not read: every sample gets --sigma-xy 0.05 m and "
            "--sigma-yaw-deg 2") in err, err
    assert "point_x" not in err



@pytest.mark.parametrize("option,value,needle", [("--sigma-xy", "1e300", "1e+300 m is over 1000 m"),
                                                 ("--sigma-yaw-deg", "1e-9", "1e-09 deg is finer than any")])
def test_sigmas_no_tracking_has_exit_2(option, value, needle, tmp_path, capsys):
    """Probe (session 26): `--sigma-xy 1e300` was accepted, so the imported positions carried no
    weight at all. The sigmas are held to schema.SIGMA_LIMITS, as the case file's are: exit 2."""
    data = tmp_path / "own.csv"
    data.write_bytes((CASE.parent / "front-to-rear-tracked.trajectory.csv").read_bytes())
    out = tmp_path / "new.toml"
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), "--columns", "yaw=yaw_deg",
                 option, value]) == 2
    err = capsys.readouterr().err
    assert f"{option}: " + needle in err, err
    assert not out.exists()


def test_a_file_of_one_vehicle_takes_vehicle(tmp_path, capsys):
    """`--vehicle A` names the car of a file without a vehicle column: its samples become A's tracked
    observations (equal to the simulation to the trajectory file's rounding, 1e-6 m); B's tracked
    samples are the case's own, kept (until session 30 they were dropped: the docs say they stay)."""
    sims, _, _ = _simulated(1.0)
    data = tmp_path / "a.csv"
    data.write_text("t,x,y,yaw\n" + "".join(f"{float(t)!r},{float(x)!r},{float(y)!r},{float(yaw)!r}\n" for t, x, y, yaw in sims["A"]))
    out = tmp_path / "a.toml"
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), "--vehicle", "A",
                 "--units", "yaw=rad"]) == 0
    tr = load_case(out).observations.trajectory
    a = tr.vehicle == "A"
    assert a.sum() == len(sims["A"]) and (tr.vehicle[~a] == "B").all()
    assert (~a).sum() == (load_case(CASE).observations.trajectory.vehicle == "B").sum()
    np.testing.assert_allclose(tr.x[a], sims["A"][:, 1], rtol=0, atol=1e-6)



def test_simulates_own_trajectory_round_trips_with_at_rest(tmp_path, capsys):
    """`workbench simulate` writes rows until each car rests, so no last second of them shows a car
    standing, and the import said "still moving" of a car simulate had just put at rest. With
    --at-rest A,B (and its yaw_deg column read by default, degrees) each car's last sample becomes its
    rest position, equal to summary.json's rest to the file's printed precision (repr of a float:
    exact); an id the data lack is exit 2 naming --at-rest."""
    import json
    import tomllib

    base = ROOT / "experiments" / "cases" / "front-to-rear.toml"
    sim = tmp_path / "sim"
    assert main(["simulate", str(base), "--out", str(sim)]) == 0
    out = tmp_path / "back.toml"
    assert main(["import-trajectory", str(sim / "trajectory.csv"), "--case", str(base), "--out", str(out)]) == 0
    assert "still moving at the end of its data" in capsys.readouterr().out
    out2 = tmp_path / "rest.toml"
    assert main(["import-trajectory", str(sim / "trajectory.csv"), "--case", str(base), "--out", str(out2),
                 "--at-rest", "A,B"]) == 0
    assert capsys.readouterr().out.count("declared at rest (--at-rest)") == 2
    rest = {r["vehicle"]: r for r in tomllib.loads(out2.read_text())["observations"]["rest"]}
    truth = json.loads((sim / "summary.json").read_text())["rest"]
    for vid in ("A", "B"):
        for k in ("x", "y", "yaw_deg"):
            assert rest[vid][k] == pytest.approx(truth[vid][k], abs=1e-9), (vid, k)
    assert main(["import-trajectory", str(sim / "trajectory.csv"), "--case", str(base), "--out",
                 str(tmp_path / "c.toml"), "--at-rest", "C"]) == 2
    assert "--at-rest: no vehicle of the data has id 'C'" in capsys.readouterr().err


SLIDE = ROOT / "experiments" / "cases" / "one-vehicle" / "single-car-slide.toml"


def _slide_rows():
    """The one-vehicle example's own tracked samples (t, x, y, yaw deg; the car turns to 192 deg)."""
    lines = (SLIDE.parent / "single-car-slide.trajectory.csv").read_text().splitlines()[1:]
    return [[float(c) for c in l.split(",")[1:5]] for l in lines]


def test_a_column_given_twice_exits_2(tmp_path, capsys):
    """Probe (session 29): a header `vehicle,t,x,y,yaw,x` was read from the first `x` with no word
    (the case loader's own reader refuses it): which copy is the data is the user's to say."""
    data = tmp_path / "dup.csv"
    data.write_text("vehicle,t,x,y,yaw,x\n" + "".join(f"A,{t},{x},{y},{w},{x * 1000}\n" for t, x, y, w in _slide_rows()))
    out = tmp_path / "dup.toml"
    assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "line 1: column(s) 'x' appear more than once" in err and "Traceback" not in err, err
    assert not out.exists()


def test_radians_read_as_degrees_warn_and_degrees_read_as_radians_name_the_option(tmp_path, capsys):
    """Probe (session 29): headings in radians read as degrees (the default unit) are 57 times too
    small and never jump, so the sample-to-sample check cannot see them: exit 0 with a rest heading
    of 3.4 deg for a car that stops at 192 deg. Now a warning names --units yaw=rad (the headings all
    lie within +-2 pi 'deg' while the car turns by 3.3 of them). The opposite mistake, degree data
    with --units yaw=rad, jumps: exit 2, and the message now says the option may be the cause
    (it told the user to add it), and how many bad rows it did not list."""
    rows = _slide_rows()
    rad = tmp_path / "rad.csv"
    rad.write_text("vehicle,t,x,y,yaw\n" + "".join(f"A,{t},{x},{y},{math.radians(w)!r}\n" for t, x, y, w in rows))
    assert main(["import-trajectory", str(rad), "--case", str(SLIDE), "--out", str(tmp_path / "r.toml")]) == 0
    err = capsys.readouterr().err
    turn = math.radians(max(r[3] for r in rows) - min(r[3] for r in rows))       # 3.34 'deg'
    assert f"warning: every heading read lies within +-6.28 deg of zero (a car turns by at most {turn:.3g} deg)" in err, err
    assert "give --units yaw=rad" in err
    assert main(["import-trajectory", str(rad), "--case", str(SLIDE), "--out", str(tmp_path / "r2.toml"),
                 "--units", "yaw=rad"]) == 0
    assert "every heading read" not in capsys.readouterr().err    # read right: no warning
    # at the file's 0.25 s a 57-fold turn wraps (mod 360) to less than the yaw-rate limit allows;
    # at 50 Hz (the samples interpolated) it cannot
    a = np.array(rows)
    t = np.arange(a[0, 0], a[-1, 0] + 1e-9, 0.02)
    dense = np.column_stack([t] + [np.interp(t, a[:, 0], a[:, k]) for k in (1, 2, 3)])
    deg = tmp_path / "deg.csv"
    deg.write_text("vehicle,t,x,y,yaw\n" + "".join(f"A,{t:.6f},{x:.6f},{y:.6f},{w:.5f}\n" for t, x, y, w in dense))
    assert main(["import-trajectory", str(deg), "--case", str(SLIDE), "--out", str(tmp_path / "d.toml"),
                 "--units", "yaw=rad"]) == 2
    err = capsys.readouterr().err
    assert "a heading in degrees read as radians (--units yaw=rad was given: is the column in degrees?)" in err, err
    shown = err.count("the heading turns")
    assert shown == 10 and "more problems not listed" in err and "rows not shown)" in err and "Traceback" not in err, err


def test_one_vehicle_data_not_starting_at_the_initial_state_warn(tmp_path, capsys):
    """Probe (session 29): with --impact-time 0.9 the slide's first sample kept (t = 0.1 s) lies
    21.6 m from where the case starts the car at t = 0, which 70 km/h covers in 2 m: a two-car case
    warned, a one-vehicle case said nothing. The same check now runs against its initial_state."""
    data = tmp_path / "slide.csv"
    data.write_text("vehicle,t,x,y,yaw\n" + "".join(f"A,{t},{x},{y},{w}\n" for t, x, y, w in _slide_rows()))
    assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--out", str(tmp_path / "a.toml")]) == 0
    assert "first sample" not in capsys.readouterr().err          # the data start where the case has the car
    assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--out", str(tmp_path / "b.toml"),
                 "--impact-time", "0.9"]) == 0
    err = capsys.readouterr().err
    first = next(r for r in _slide_rows() if r[0] >= 0.9 + 0.1 - 1e-9)   # the data's own sample at t = 0.1 s
    assert f"warning: A: its first sample (t = 0.1 s) is at ({first[1]:.4g}, {first[2]:.4g}) m" in err, err
    assert "at t = 0: 21.6 m" in err, err


@pytest.mark.parametrize("text,needle", [
    ("", "the file is empty"),
    ("vehicle;t;x;y;yaw\nA;0;0;0;0\n", "the values are separated by semicolons; this importer reads comma-separated"),
])
def test_an_empty_or_semicolon_file_says_what_it_is(text, needle, tmp_path, capsys):
    """Probe (session 29): both were exit 2 with "no column for ... (the header is ...); give
    --vehicle ID", a hint beside the point. Now the message says what the file is."""
    data = tmp_path / "odd.csv"
    data.write_text(text)
    assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--out", str(tmp_path / "o.toml")]) == 2
    err = capsys.readouterr().err
    assert needle in err and "--vehicle" not in err and "Traceback" not in err, err


def test_the_cases_tracked_samples_of_other_vehicles_are_kept(tmp_path, capsys):
    """Session 30's probe: importing car A's track into a case that tracks A and B wrote a trajectory
    file of A's samples alone, exit 0 (B's 26 samples gone), though the docs say the other vehicles'
    observations are kept. Now B's rows are carried over as the case had them (to the file's
    rounding: 1e-6 m, 1e-5 deg) and the terminal says so. Also: a case naming its vehicle table by a
    relative path imports (it was exit 1, the staged copy's path not found), into another folder too."""
    import shutil

    sims, _, _ = _simulated(3.0)
    data = tmp_path / "a-only.csv"
    _export(data, {"A": sims["A"]})
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(CASE, src / CASE.name)
    shutil.copy(CASE.with_name(CASE.stem + ".trajectory.csv"), src / (CASE.stem + ".trajectory.csv"))
    shutil.copy(ROOT / "experiments" / "vehicles.toml", src / "mytable.toml")
    text = (src / CASE.name).read_text()
    (src / CASE.name).write_text('vehicle_table = "mytable.toml"\n' + text)
    out = tmp_path / "elsewhere" / "new.toml"
    out.parent.mkdir()
    assert main(["import-trajectory", str(data), "--case", str(src / CASE.name), "--out", str(out), *ARGS]) == 0
    said = capsys.readouterr().out
    old = load_case(src / CASE.name).observations.trajectory
    new = load_case(out).observations.trajectory
    b_old, b_new = old.vehicle == "B", new.vehicle == "B"
    assert b_old.sum() == b_new.sum() > 0 and f"B: {b_old.sum()} tracked samples kept from the case" in said, said
    for k in ("t", "x", "y"):
        assert np.allclose(getattr(new, k)[b_new], getattr(old, k)[b_old], atol=1e-6), k
    assert np.allclose(np.degrees(new.yaw[b_new]), np.degrees(old.yaw[b_old]), atol=1e-5)
    assert np.allclose(new.sigma_xy[b_new], old.sigma_xy[b_old])
    assert (new.vehicle == "A").sum() == len(sims["A"]) - 1 or (new.vehicle == "A").sum() == len(sims["A"])


def test_a_yaw_column_named_in_degrees_gives_no_radians_warning(tmp_path, capsys):
    """Session 30's probe: `simulate`'s own trajectory.csv of a nearly straight run (headings within
    +-6.3 deg, the column `yaw_deg`) imported with the radians warning, which invites a user to
    "mend" right data with --units yaw=rad. A column whose name says degrees says its unit; the same
    numbers under a plain `yaw` header still warn (the warning's own test above)."""
    rows = [(0.1 * k, 2.0 * k, 0.05 * k, 0.5 * k) for k in range(1, 11)]    # 5 m/s, heading 0.5 -> 5 deg
    for header, warned in (("yaw_deg", False), ("yaw", True)):
        data = tmp_path / f"{header}.csv"
        data.write_text(f"vehicle,t,x,y,{header}\n" + "".join(f"A,{t:.1f},{x},{y},{w}\n" for t, x, y, w in rows))
        assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--out", str(tmp_path / f"{header}.toml"),
                     "--force"]) == 0
        assert ("every heading read lies within" in capsys.readouterr().err) == warned, header


def test_a_unit_in_a_column_name_is_not_overruled_by_the_default(tmp_path, capsys):
    """Session 38's probe: columns x_ft, y_ft were read as metres (exit 0, no word; `speed` then gave
    119.9 km/h for a slide at 45) and a spin in yaw_rad was read as degrees, silent. A column whose
    name states a unit other than the one it would be read in is exit 2 naming the column and the
    option, where no --units was given; given, the data are read as the user said, with a warning.
    Also: a file with no header (line 1 is data) says so, not "give --vehicle"; a 'Vehicle' column
    beside --vehicle is named (every car's rows were read as one car's); a heading past the case
    format's +-1800 deg is named at its line, not in a staged file of the case being made."""
    rows = _slide_rows()
    data = tmp_path / "feet.csv"
    data.write_text("t_s,x_ft,y_ft,yaw_deg\n" + "".join(f"{t},{x / FT},{y / FT},{w}\n" for t, x, y, w in rows))
    out = tmp_path / "feet.toml"
    args = ["import-trajectory", str(data), "--case", str(SLIDE), "--vehicle", "A", "--columns", "t=t_s,x=x_ft,y=y_ft"]
    assert main(args + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "columns 'x_ft' and 'y_ft' say ft, but the positions would be read in m (the default): give " \
           "--units x=ft,y=ft" in err and err.count("say ft") == 1, err
    assert not out.exists()
    assert main(args + ["--out", str(out), "--units", "x=ft,y=ft"]) == 0          # read as the name says
    np.testing.assert_allclose(load_case(out).observations.trajectory.x, [r[1] for r in rows], atol=1e-6)
    assert main(args + ["--out", str(tmp_path / "m.toml"), "--units", "x=m,y=m"]) == 0   # the user's word, warned
    assert "column 'x_ft' says ft, but --units x=m reads it in m" in capsys.readouterr().err
    rad = tmp_path / "rad.csv"
    rad.write_text("t,x,y,yaw_rad\n" + "".join(f"{t},{x},{y},{math.radians(w)}\n" for t, x, y, w in rows))
    assert main(["import-trajectory", str(rad), "--case", str(SLIDE), "--vehicle", "A", "--columns", "yaw=yaw_rad",
                 "--out", str(tmp_path / "rad.toml")]) == 2
    assert "column 'yaw_rad' says rad, but yaw would be read in deg (the default): give --units yaw=rad" in \
        capsys.readouterr().err
    bare = tmp_path / "bare.csv"
    bare.write_text("".join(f"A,{t},{x},{y},{w}\n" for t, x, y, w in rows))
    assert main(["import-trajectory", str(bare), "--case", str(SLIDE), "--out", str(tmp_path / "bare.toml")]) == 2
    err = capsys.readouterr().err
    assert "line 1 is data, not a header" in err and "--vehicle" not in err, err
    cap = tmp_path / "cap.csv"
    cap.write_text("Vehicle,t,x,y,yaw\n" + "".join(f"A,{t},{x},{y},{w}\n" for t, x, y, w in rows))
    assert main(["import-trajectory", str(cap), "--case", str(SLIDE), "--vehicle", "A",
                 "--out", str(tmp_path / "cap.toml")]) == 2
    assert "the file has a 'Vehicle' column: --vehicle is for a file of one vehicle" in capsys.readouterr().err
    # headings past the case format's +-1800 deg: said at the input's line and column (the message named
    # the staged trajectory file, which does not exist)
    spin = tmp_path / "spin.csv"
    spin.write_text("t,x,y,yaw\n" + "".join(f"{t},{x},{y},{w + (1800.0 if k == 3 else 0.0)}\n"
                                            for k, (t, x, y, w) in enumerate(rows)))
    assert main(["import-trajectory", str(spin), "--case", str(SLIDE), "--vehicle", "A",
                 "--out", str(tmp_path / "spin.toml")]) == 2
    err = capsys.readouterr().err
    assert "spin.csv: line 5: column 'yaw': heading" in err and "is beyond +-1800 deg" in err, err
    assert "spin.trajectory.csv" not in err
    # an impact time past the data (meant in ms): the option's unit and the data's clock span are named
    assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--vehicle", "A",
                 "--columns", "t=t_s,x=x_ft,y=y_ft", "--units", "x=ft,y=ft", "--impact-time", "500",
                 "--out", str(tmp_path / "late.toml")]) == 2
    err = capsys.readouterr().err
    assert f"--impact-time, in seconds of the data's clock whatever --units t= says; the data's clock runs " \
           f"{rows[0][0]:g} to {rows[-1][0]:g} s" in err, err


def test_every_column_named_in_a_unit_gets_its_own_message_beside_a_pair():
    """Session 40's probe: with x and y in ft (one message for the pair), the time column 'time-ms' and
    the heading 'yaw [rad]' were also said as "columns 'x_ft' and 'y_ft' say ms ... give --units
    x=ms,y=ms", a hint that the next run refuses ('unit ms of x not known'). Reference: each message
    names its own column and the --units of its own quantity (docs/interface.md, import-trajectory)."""
    from workbench.measured.import_checks import named_unit_problems

    names = {"t": "time-ms", "x": "x_ft", "y": "y_ft", "yaw": "yaw [rad]"}
    errors, warnings = named_unit_problems(names, {})
    assert warnings == [] and len(errors) == 3, errors
    assert sum("columns 'x_ft' and 'y_ft' say ft" in e and "--units x=ft,y=ft" in e for e in errors) == 1, errors
    assert any("column 'time-ms' says ms" in e and "--units t=ms" in e for e in errors), errors
    assert any("column 'yaw [rad]' says rad" in e and "--units yaw=rad" in e for e in errors), errors
    assert not any("x=ms" in e or "x=rad" in e for e in errors), errors


@pytest.mark.parametrize("quantity, column, unit", [
    ("x", "X_m", "m"), ("y", "Y position", None), ("x", "pos_x", None), ("t", "time", None), ("t", "t", None),
    ("yaw", "yaw(deg)", "deg"), ("yaw", "heading rad", "rad"), ("yaw", "heading_radian", "rad"),
    ("yaw", "gradient", None), ("x", "x_in", None), ("x", "X (in)", "in"), ("x", "X [ft]", "ft"),
    ("x", "x_metre", "m"), ("t", "time_seconds", "s"), ("t", "t_milliseconds", "ms"), ("t", "timestamp_us", "us"),
])
def test_the_unit_a_column_name_states(quantity, column, unit):
    """import_checks.named_unit: the unit a column's last word states (the session's review listed real
    names: no unit where none is written, 'in' only in brackets, long forms read, a unit the importer does
    not read, us, named as itself so that the import refuses it)."""
    from workbench.measured.import_checks import named_unit

    assert named_unit(quantity, column) == unit


def test_digit_separators_are_no_number_and_a_decimal_comma_is_named(tmp_path, capsys):
    """Session 30's probe: `2_1.23` was read as 21.23 (Python's float() takes PEP 515 digit
    separators), and a decimal comma `0,743` was refused with no hint. Both importers and the case
    loader share one reader of numbers (schema.cell_number)."""
    from workbench.cases.schema import cell_number

    assert cell_number("21.23") == 21.23 and cell_number(" -1e3 ") == -1000.0
    for cell, why in (("2_1.23", "underscores"), ("0,743", "a decimal comma")):
        with pytest.raises(ValueError, match=why):
            cell_number(cell)
    data = tmp_path / "sep.csv"
    data.write_text('vehicle,t,x,y,yaw\nA,0.1,2_1.23,0.0,1.0\nA,0.2,"0,743",0.0,1.0\n')
    assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--out", str(tmp_path / "s.toml")]) == 2
    err = capsys.readouterr().err
    assert "line 2: column 'x': '2_1.23' is not a number (underscores are no part of a number)" in err, err
    assert "line 3: column 'x': '0,743' is not a number (a decimal comma? write a decimal point (0.743))" in err, err


def test_a_car_with_samples_only_before_the_impact_keeps_its_observations(tmp_path, capsys):
    """Session 32's probe: B's two rows, both before the impact, made B 'imported' with 0 samples:
    its 15 tracked samples and its rest position in the case were dropped (exit 0), and the warning
    said B "still moves at the end of its data". A car with no sample at or after the impact is
    not in these data: its observations in the case stay as they were (counted from the case)."""
    sims, _, _ = _simulated(3.0)
    data = tmp_path / "ab.csv"
    _export(data, {"A": sims["A"]})
    with open(data, "a") as fh:   # B: two rows before the impact only (the data's clock: impact at 2 s)
        fh.write(f"1800.0,B,{sims['B'][0, 1] / FT},{sims['B'][0, 2] / FT},{sims['B'][0, 3]}\n"
                 f"1900.0,B,{sims['B'][0, 1] / FT},{sims['B'][0, 2] / FT},{sims['B'][0, 3]}\n")
    out = tmp_path / "ab.toml"
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(out), *ARGS]) == 0
    err = capsys.readouterr().err
    assert "B: all 2 of its samples are before the impact (t < 0): not imported" in err, err
    old, new = load_case(CASE).observations, load_case(out).observations
    assert (new.trajectory.vehicle == "B").sum() == (old.trajectory.vehicle == "B").sum() > 0
    assert [r for r in new.rest if r.vehicle == "B"] == [r for r in old.rest if r.vehicle == "B"] != []
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(tmp_path / "x.toml"),
                 *ARGS, "--at-rest", "B"]) == 2
    assert "every sample of it is before the impact" in capsys.readouterr().err


def test_an_unwrapped_spin_imports_with_its_rest_heading_wrapped(tmp_path, capsys):
    """Session 32's probe: a car's headings unwrapped through two more turns (the slide's 192 deg
    written as 912: tracked rows may run to +-1800 deg) ended in exit 1 naming a staging folder,
    since a rest heading may only be +-720. The rest heading is now wrapped into (-180, 180]
    (residuals compare headings modulo 360): 912 - 1080 = -168 deg, the tracked rows as given."""
    rows = _slide_rows()
    data = tmp_path / "spin.csv"
    data.write_text("vehicle,t,x,y,yaw\n" + "".join(f"A,{t},{x},{y},{w + 720.0}\n" for t, x, y, w in rows))
    out = tmp_path / "spin.toml"
    assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--out", str(out), "--at-rest", "A"]) == 0
    case = load_case(out)
    rest = math.degrees(case.observations.rest[0].yaw)
    assert rest == pytest.approx(180.0 - (180.0 - (rows[-1][3] + 720.0)) % 360.0, abs=1e-9)
    assert -180.0 < rest <= 180.0
    # the tracked rows as given, but for the last, which is the rest position (one measurement counted once)
    assert len(case.observations.trajectory.t) == len(rows) - 1
    assert math.degrees(case.observations.trajectory.yaw[-1]) == pytest.approx(rows[-2][3] + 720.0, abs=1e-5)


def test_degrees_read_as_radians_and_feet_read_as_metres_warn(tmp_path, capsys):
    """Session 32's probe: two unit mistakes passed with exit 0 and no word. (1) Headings in degrees
    that turn to 9 deg (the slide's, scaled) read with --units yaw=rad: no 4-Hz step jumps beyond the
    yaw-rate limit, and they made a spin of 516 deg; a heading read as radians beyond a full turn
    now warns (headings beyond +-1800 deg were exit 2 already). (2) Positions in feet read as metres: the first samples move 3.28 x too fast,
    295 km/h against the case's bounds of at most 130 km/h for the initial speed (one-vehicle:
    1.25 x the bound, the tracking noise's margin). Read right, neither warns."""
    rows = _slide_rows()
    deg = tmp_path / "deg.csv"
    top = max(abs(r[3]) for r in rows)
    deg.write_text("vehicle,t,x,y,yaw\n" + "".join(f"A,{t},{x},{y},{w * 9.0 / top}\n" for t, x, y, w in rows))
    assert main(["import-trajectory", str(deg), "--case", str(SLIDE), "--out", str(tmp_path / "a.toml"),
                 "--units", "yaw=rad"]) == 0
    assert "more than a full turn from the x axis: if the yaw column is in degrees" in capsys.readouterr().err
    feet = tmp_path / "feet.csv"
    feet.write_text("vehicle,t,x,y,yaw\n" + "".join(f"A,{t},{x / FT!r},{y / FT!r},{w}\n" for t, x, y, w in rows))
    assert main(["import-trajectory", str(feet), "--case", str(SLIDE), "--out", str(tmp_path / "b.toml")]) == 0
    err = capsys.readouterr().err
    assert "A: its first samples move at" in err and "1.25 x the highest speed the case allows (130 km/h)" in err, err
    for data, units in ((deg, []), (feet, ["--units", "x=ft,y=ft"])):
        assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--out", str(tmp_path / "c.toml"),
                     "--force", *units]) == 0
        err = capsys.readouterr().err
        assert "first samples move" not in err and "full turn" not in err, err


def test_the_importers_say_what_simulate_would_say_of_the_case_they_wrote(tmp_path, capsys):
    """Session 32's probe: `--sigma-xy 30` (docs/case-format.md: above 2 m is warned of, "centimetres
    typed as metres?") imported without a word; `simulate` on the result then warned. The importer
    now prints the written case's plausibility warnings. And a rest position not carried over
    for a record too short to tell a stop says so (it said the car "still moves")."""
    rows = _slide_rows()
    data = tmp_path / "slide.csv"
    data.write_text("vehicle,t,x,y,yaw\n" + "".join(f"A,{t},{x},{y},{w}\n" for t, x, y, w in rows))
    assert main(["import-trajectory", str(data), "--case", str(SLIDE), "--out", str(tmp_path / "a.toml"),
                 "--sigma-xy", "30"]) == 0
    assert "sigma_xy 30 m is above 2 m (centimetres typed as metres?)" in capsys.readouterr().err
    one = tmp_path / "one.csv"
    one.write_text("vehicle,t,x,y,yaw\n" + "A,{},{},{},{}\n".format(*rows[0]))
    assert main(["import-trajectory", str(one), "--case", str(SLIDE), "--out", str(tmp_path / "b.toml")]) == 0
    err = capsys.readouterr().err
    assert "not carried over: its record is too short to tell whether it stopped" in err, err
    assert "still moves" not in err, err


def _stopped_rows(sims: dict, deg: bool = True) -> dict:
    """The round trip's simulated samples (yaw in degrees where ``deg``), as {vehicle: list of (t, x, y, yaw)}."""
    return {v: [(float(t), float(x), float(y), float(math.degrees(w) if deg else w)) for t, x, y, w in s]
            for v, s in sims.items()}


def _write(path: Path, rows: dict) -> Path:
    path.write_text("vehicle,t,x,y,yaw\n" + "".join(f"{v},{float(t)!r},{float(x)!r},{float(y)!r},{float(w)!r}\n"
                                                     for v, rs in rows.items()
                                                     for t, x, y, w in rs))
    return path


def test_a_car_standing_but_still_turning_is_not_at_rest(tmp_path, capsys):
    """Session 34's probe: the rest test looked at the CG's slope alone, so a car standing still while
    its heading rose at 40 deg/s was 'at rest' and its last heading its rest heading, exit 0. The
    round trip's data (both cars stop after about 2 s; the data run to 12 s) with car A's heading
    rising at 40 deg/s over its last 1.5 s: A is not at rest (the yaw rate's slope, 40 deg/s, is
    above REST_YAW_RATE = 6), the message says it turns; B, unchanged, is. Unit check of at_rest:
    the same samples with the heading constant are at rest."""
    sims, _, _ = _simulated(12.0)
    rows = _stopped_rows(sims)
    t_end = rows["A"][-1][0]
    rows["A"] = [(t, x, y, w + 40.0 * max(0.0, t - (t_end - 1.5))) for t, x, y, w in rows["A"]]
    assert not at_rest(np.array(rows["A"])) and at_rest(np.array(_stopped_rows(sims)["A"]))
    out = tmp_path / "turning.toml"
    assert main(["import-trajectory", str(_write(tmp_path / "turning.csv", rows)), "--case", str(CASE),
                 "--out", str(out), "--units", "yaw=deg"]) == 0
    printed = capsys.readouterr()
    assert [r.vehicle for r in load_case(out).observations.rest] == ["B"]
    assert "turns at 40 deg/s" in printed.err, printed.err


def test_small_headings_in_radians_warn_even_when_no_car_turns(tmp_path, capsys):
    """Session 34's probe: headings of 2-8 deg in radians (0.03-0.14) read as degrees were silent where
    no car turned by more than a degree as read, and the estimate's speeds were 38 and 32 km/h against
    50 and 20. Now every heading within +-2 pi 'deg' warns while no yaw unit is given; --units yaw=deg
    (the user says degrees) silences it. The round trip's data, A's heading turning by 0.3 rad."""
    sims, _, _ = _simulated(12.0)
    data = _write(tmp_path / "rad.csv", _stopped_rows(sims, deg=False))
    assert max(abs(w) for s in sims.values() for w in s[:, 3]) < 2 * math.pi    # the premise: radians here
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(tmp_path / "a.toml")]) == 0
    assert "give --units yaw=rad" in capsys.readouterr().err
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(tmp_path / "b.toml"),
                 "--units", "yaw=deg"]) == 0
    assert "every heading read" not in capsys.readouterr().err


def test_the_approach_imported_as_post_impact_motion_warns_with_the_impact_time(tmp_path, capsys):
    """Session 34's probe: a file on a clock with the impact at 5 s, imported without --impact-time, put
    car A behind the impact point 'after' the impact, exit 0 without a word. The round trip's samples
    shifted to a clock with the impact at 5 s, with car A's approach before it (from 3 s, at its impact
    velocity, so 2 s x 50 km/h = 27.8 m back): without --impact-time a warning says A's samples approach
    its impact position and gives the closest approach on the data's clock, 5 s (to the 10-Hz step);
    with --impact-time 5 no such warning."""
    sims, _, _ = _simulated(6.0)
    case = load_case(CASE)
    a = next(v for v in case.vehicles if v.id == "A").impact_state
    rows = _stopped_rows(sims)
    rows = {v: [(t + 5.0, x, y, w) for t, x, y, w in rs] for v, rs in rows.items()}
    vx, vy = a.speed * math.cos(a.course), a.speed * math.sin(a.course)
    rows["A"] = [(t, a.x + vx * (t - 5.0), a.y + vy * (t - 5.0), math.degrees(a.yaw))
                 for t in np.round(np.arange(3.0, 4.95, 0.1), 10)] + rows["A"]
    data = _write(tmp_path / "pre.csv", rows)
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(tmp_path / "a.toml"),
                 "--units", "yaw=deg"]) == 0
    err = capsys.readouterr().err
    assert re.search(r"A: its samples approach its impact position: they start 2\d\.\d m from it .* the closest "
                     r"approach is at 5 s there", err), err
    assert main(["import-trajectory", str(data), "--case", str(CASE), "--out", str(tmp_path / "b.toml"),
                 "--units", "yaw=deg", "--impact-time", "5"]) == 0
    assert "approach" not in capsys.readouterr().err


def test_a_car_declared_at_rest_that_moves_warns_and_rest_headings_are_exact(tmp_path, capsys):
    """Session 34's probe: --at-rest on a car whose data end while it moves made its last sample a rest
    position without a word (a typo in --at-rest does that); now a warning gives the data's speed at their
    end (the slope at the last sample of a quadratic fit over the last second, so that a car braking to a
    stop at the end of the data, as in `simulate`'s own export, does not warn).
    And the rest heading wrapped into (-180, 180] is exact: 7.7246 came out 7.7246000000000095
    (180 - (180 - y) % 360); math.remainder is exact."""
    sims, _, _ = _simulated(1.2)                       # both cars still moving at 1.2 s
    rows = _stopped_rows(sims)
    rows["B"] = [(t, x, y, 7.7246) for t, x, y, _ in rows["B"]]
    out = tmp_path / "a.toml"
    assert main(["import-trajectory", str(_write(tmp_path / "m.csv", rows)), "--case", str(CASE), "--out", str(out),
                 "--units", "yaw=deg", "--at-rest", "B"]) == 0
    err = capsys.readouterr().err
    assert re.search(r"B: declared at rest \(--at-rest\), though at the end of its data it moves at [\d.]+ m/s",
                     err), err
    assert "A: declared" not in err
    assert 'yaw_deg = 7.7246\n' in out.read_text()
    # the documented use, `simulate`'s own trajectory.csv (rows end at the stop, 0.03 m/s) with --at-rest A,B:
    # no such warning (the last second's mean speed, most of a 1.3 s slide, gave 3.5 m/s: session 34's probe)
    sim = tmp_path / "sim"
    assert main(["simulate", str(ROOT / "experiments" / "cases" / "front-to-rear.toml"), "--out", str(sim)]) == 0
    capsys.readouterr()
    assert main(["import-trajectory", str(sim / "trajectory.csv"), "--case", str(CASE), "--out",
                 str(tmp_path / "round.toml"), "--at-rest", "A,B"]) == 0
    assert "declared at rest" not in capsys.readouterr().err


def test_the_rest_rules_yaw_rate_reads_wrapped_headings_and_scales_with_the_noise():
    """Session 34's review: (1) the yaw-rate slope was fitted to the heading column as given, so a car
    parked at 180 deg with headings wrapped into (-180, 180] (179.5, -179.8, ...) read as turning at
    tens of deg/s and lost its rest position; the headings are unwrapped first. (2) The 6 deg/s limit
    is 3 standard errors of the slope only at 2 deg and 10 Hz: at 5 deg of noise it is 3 x 5 / sqrt(sum
    (t - mean t)^2) = 14.3 deg/s over 1 s at 10 Hz (sum = 1.1 s^2), so a parked car's slope of 10 deg/s
    (within 3 standard errors of zero there) is at rest at 5 deg and not at the default 2 deg."""
    from workbench.measured.import_trajectory import yaw_rate_limit

    t = np.round(np.arange(0.0, 3.0001, 0.1), 10)
    wrapped = np.column_stack([t, np.full_like(t, 4.0), np.full_like(t, 2.0),
                               np.where(np.arange(len(t)) % 2, -179.8, 179.7)])
    assert at_rest(wrapped)
    last = t[t >= t[-1] - 1.0 - 1e-9]
    assert yaw_rate_limit(wrapped, 5.0) == pytest.approx(3 * 5.0 / math.sqrt(((last - last.mean()) ** 2).sum()))
    assert yaw_rate_limit(wrapped, 2.0) == 6.0                       # 5.72 < REST_YAW_RATE: the constant
    slow = wrapped.copy()
    slow[:, 3] = 30.0 + 10.0 * t                                      # turning at 10 deg/s
    assert not at_rest(slow, sigma_yaw_deg=2.0) and at_rest(slow, sigma_yaw_deg=5.0)
