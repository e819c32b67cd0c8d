"""System identification (ubot_env.sysid): a hidden robot's plant recovered from its own link,
its log round trip, bad logs refused, and robot files."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest

from ubot_env.params import RobotParams
from ubot_env.sysid import drive_model as dm
from ubot_env.sysid import experiment, fit, log, robot_file
from ubot_env.sysid.experiment import QUICK_PLAN

HIDDEN_SEED = 3
IDENTIFIED = ("back_emf_1", "back_emf_2", "back_emf_3", "motor_resistance_1",
              "motor_resistance_2", "motor_resistance_3", "coulomb_friction", "body_inertia",
              "backlash", "wheel_radius_1", "wheel_radius_2", "wheel_radius_3", "wheel_base")


def _off_design() -> np.ndarray:
    """A start away from the design, whose friction, inertia and backlash the hidden robots
    share (a fit started at the design would start at their truth)."""
    start = dm.params_for(RobotParams())
    start[dm.P_K:dm.P_K + 3] *= 1.05
    start[dm.P_R:dm.P_R + 3] *= 0.9
    start[dm.P_COULOMB] *= 1.3
    start[dm.P_INERTIA] *= 1.2
    start[dm.P_BACKLASH] *= 0.7
    return start


@pytest.fixture(scope="module")
def hidden() -> RobotParams:
    return experiment.hidden_robot(HIDDEN_SEED)


@pytest.fixture(scope="module")
def record(hidden):
    _, runner = experiment.sim_robot(hidden, seed=11)
    return runner.run(QUICK_PLAN)


@pytest.fixture(scope="module")
def result(record):
    return fit.fit_record(record, start=_off_design())


def test_the_hidden_robot_is_one_drawn_from_the_tolerances(hidden) -> None:
    assert hidden.tolerances.zero and not hidden.build.exact
    assert hidden == experiment.hidden_robot(HIDDEN_SEED)
    assert hidden != experiment.hidden_robot(HIDDEN_SEED + 1)


def test_the_model_reproduces_the_simulated_drives_to_the_encoder_quantum(record, hidden):
    """With the hidden robot's own values (and its true starting gaps), the fit's model
    runs the excitations as the simulator did, to about the encoders' quantisation."""
    setup = dm.ModelSetup.for_design(RobotParams())
    p = dm.params_for(hidden)
    run = fit._runs(record)[0]  # the first spin: the robot starts at rest, gaps at 0
    out = dm.simulate(setup, p, run.duty, run.signs, run.age, run.period, np.zeros(3),
                      np.zeros(3))
    model = np.diff(out[:, :3] * setup.counts_per_rad, axis=0)
    rms = float(np.sqrt(np.mean((model - np.diff(run.counts, axis=0)) ** 2)))
    assert rms < 0.6  # counts per 20 ms; a floor()'s difference alone is ~0.4


def test_the_drive_fit_recovers_each_motor_from_three_spins(record, hidden) -> None:
    """The fast check: the drive fit alone, on three of the spins, with the radii known,
    from the design, which is not where these motors are (the tolerances scatter each
    motor's constant by 4 % and resistance by 5 %). The slow tests start every parameter
    away from the design."""
    truth, p = fit.truth_values(hidden), dm.params_for(hidden)
    spins = dataclasses.replace(record, excitations=record.excitations[:3])
    estimates, *_ = fit.fit_drives(spins, RobotParams(), p[dm.P_RADIUS:dm.P_RADIUS + 3],
                                   p[dm.P_BASE])
    for k in (1, 2, 3):
        assert estimates[f"back_emf_{k}"].value == pytest.approx(truth[f"back_emf_{k}"],
                                                                 rel=0.01)
        assert estimates[f"resistance_{k}"].value == pytest.approx(
            truth[f"motor_resistance_{k}"] + RobotParams().driver.on_resistance, rel=0.05)
    assert estimates["coulomb_friction"].value == pytest.approx(truth["coulomb_friction"],
                                                                rel=0.05)
    assert estimates["body_inertia"].value == pytest.approx(truth["body_inertia"], rel=0.05)


@pytest.mark.slow
def test_the_fit_recovers_the_hidden_robots_identifiable_parameters(result, hidden) -> None:
    truth = fit.truth_values(hidden)
    # 0.4 counts is the encoders' quantisation; from a start away from the design a
    # descent can stop in the kernel's roughness a little above it (0.64 at worst over the
    # benchmark's ten robots).
    assert result.residual_rms < 0.8
    for name in IDENTIFIED:
        value = result.estimates[name].value
        assert value == pytest.approx(truth[name], rel=0.10), name
    # Each motor's own scatter (a few %: here 0.2007, 0.2062, 0.2083 V s/rad) is resolved,
    # not just the mean: each constant within 1.5 %, and the motors in the right order. (The
    # plant's numba kernel is compiled for the host CPU, so the fit moves by a few tenths of
    # a percent between machines of this kind: 0.8-1.1 % on motors 1 and 2 on one of them.)
    found = [result.estimates[f"back_emf_{k}"].value for k in (1, 2, 3)]
    true = [truth[f"back_emf_{k}"] for k in (1, 2, 3)]
    assert found == pytest.approx(true, rel=0.015)
    assert sorted(range(3), key=found.__getitem__) == sorted(range(3), key=true.__getitem__)
    # The centre of mass (a few mm off centre) to within a millimetre.
    for axis in ("com_x", "com_y"):
        assert abs(result.estimates[axis].value - truth[axis]) < 1e-3
    # Vision (SSL profile: 35 ms + up to 10 ms) and the link (10 ms + up to 20 ms).
    assert 0.030 <= result.vision_latency.value <= 0.055
    assert 0.015 <= result.link_latency.value <= 0.035


@pytest.mark.slow
def test_confidence_intervals_are_finite_and_positive(result) -> None:
    for name, e in result.estimates.items():
        assert math.isfinite(e.ci95) and e.ci95 > 0, name


@pytest.mark.slow
def test_the_calibrated_robot_carries_what_the_fit_found(result, hidden) -> None:
    calibrated = fit.calibrated_robot(result)
    truth = dm.params_for(hidden)
    found = dm.params_for(calibrated)
    assert found[dm.P_K:dm.P_K + 3] == pytest.approx(truth[dm.P_K:dm.P_K + 3], rel=0.015)
    assert found[dm.P_R:dm.P_R + 3] == pytest.approx(truth[dm.P_R:dm.P_R + 3], rel=0.05)
    assert calibrated.tolerances.zero  # one robot, built exactly


def test_the_log_round_trips_through_pandas(record, tmp_path) -> None:
    path = tmp_path / "run.csv"
    path.write_text(log.log_text(record, {"robot": "sim-random", "seed": HIDDEN_SEED}))
    table = pd.read_csv(path, comment="#")
    assert set(table["record"]) == {"sample", "vision", "ping"}
    assert (table["record"] == "sample").sum() == sum(
        len(e.response.samples) for e in record.excitations)
    back = log.read_log(path)
    assert back.header["experiment_id"] == QUICK_PLAN.experiment_id
    assert back.header["source"] == {"robot": "sim-random", "seed": HIDDEN_SEED}
    assert back.record.pings == record.pings
    assert np.allclose(np.array(back.record.vision), np.array(record.vision), rtol=1e-8)
    for a, b in zip(back.record.excitations, record.excitations, strict=True):
        assert (a.index, a.sent_ms, a.started_ms) == (b.index, b.sent_ms, b.started_ms)
        assert [s.counts for s in a.response.samples] == [s.counts for s in b.response.samples]
        assert [s.duty for s in a.response.samples] == [s.duty for s in b.response.samples]
    # What a refit sees is what the run measured: the radius fit of both agrees exactly.
    link = record.pings and fit.fit_latencies(record, RobotParams(), np.full(3, 0.03))[0]
    assert fit.fit_radii(back.record, RobotParams(), link.value * 1000)[1] == pytest.approx(
        fit.fit_radii(record, RobotParams(), link.value * 1000)[1], rel=1e-9)


def _saved(record, tmp_path) -> tuple[str, list[str]]:
    text = log.log_text(record, {"robot": "sim"})
    first, _, rest = text.partition("\n")
    return first, rest.splitlines()


def test_a_truncated_log_is_refused_naming_what_is_missing(record, tmp_path) -> None:
    first, rows = _saved(record, tmp_path)
    path = tmp_path / "cut.csv"
    path.write_text(first + "\n" + "\n".join(rows[: len(rows) // 2]) + "\n")
    with pytest.raises(log.LogError, match=r"truncated or edited: \d+ vision rows, the "
                                           r"header says \d+"):
        log.read_log(path)


def test_a_log_of_another_experiment_is_refused(record, tmp_path) -> None:
    first, rows = _saved(record, tmp_path)
    header = json.loads(first[len(log.HEADER_PREFIX):])
    header["experiment_id"] = "tune_pid-0123456789ab"
    path = tmp_path / "other.csv"
    path.write_text(log.HEADER_PREFIX + json.dumps(header) + "\n" + "\n".join(rows) + "\n")
    with pytest.raises(log.LogError, match="experiment 'tune_pid-0123456789ab', which is "
                                           "not one this code can fit"):
        log.read_log(path)
    # A CSV that is no identification log at all (a step-response table, say).
    plain = tmp_path / "steps.csv"
    plain.write_text("t,setpoint,measurement,output\n0,0.8,0,1\n")
    with pytest.raises(log.LogError, match="not an identification log"):
        log.read_log(plain)
    # A newer format version.
    header["experiment_id"], header["version"] = QUICK_PLAN.experiment_id, 2
    path.write_text(log.HEADER_PREFIX + json.dumps(header) + "\n" + "\n".join(rows) + "\n")
    with pytest.raises(log.LogError, match="format version 2"):
        log.read_log(path)


def test_a_fit_that_does_not_converge_says_so(record, monkeypatch) -> None:
    """Counts from a different machine (every wheel's counts tripled, as a robot with three
    times the encoder resolution would send) do not converge onto this design within the
    fit's evaluations."""
    monkeypatch.setattr(fit, "MAX_EVALUATIONS", 3)
    excitations = []
    for e in record.excitations:
        response = dataclasses.replace(e.response, samples=[
            dataclasses.replace(s, counts=tuple(3 * c for c in s.counts))
            for s in e.response.samples])
        excitations.append(dataclasses.replace(e, response=response))
    with pytest.raises(fit.FitError, match="did not converge"):
        fit.fit_record(dataclasses.replace(record, excitations=excitations), restarts=())


def test_a_robot_that_does_not_answer_is_one_clear_error() -> None:
    class Silent:
        def write(self, data: bytes) -> None:
            pass

        def read(self) -> bytes:
            return b""

        def ready(self) -> bool:
            return True

    from teamserver.client import RobotClient
    from teamserver.tuning_session import LinkTuningSession

    clock = [0]
    client = RobotClient(0, Silent())
    client.reset(0)

    def advance(ms: int) -> None:
        clock[0] += ms
        client.update(clock[0])

    runner = experiment.ExperimentRunner(LinkTuningSession(client, advance,
                                                           lambda: clock[0]))
    with pytest.raises(experiment.RobotSilentError, match="no status packet within 500 ms"):
        runner.wait_for_status(500)


def test_the_plan_states_its_time_and_floor() -> None:
    plan = experiment.CALIBRATION_PLAN
    assert 25 < plan.duration < 45  # s
    assert 0.3 < plan.floor_extent() < 1.0  # m, half-width of the square
    assert plan.experiment_id != QUICK_PLAN.experiment_id
    assert experiment.ExcitationPlan.from_dict(plan.as_dict()) == plan


# --- robot files ----------------------------------------------------------------------
def test_a_robot_file_round_trips(hidden, tmp_path) -> None:
    path = tmp_path / "robot.json"
    path.write_text(robot_file.robot_file_text(hidden, measured={"link_latency": 0.02}))
    back = robot_file.read_robot_file(path)
    assert back == dataclasses.replace(hidden, tolerances=back.tolerances)
    assert back.tolerances.zero
    assert robot_file.read_robot_file(path) == back


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d["robot"]["motor"].update(resistanse=2.0), r"robot\.motor\.resistanse is not "
                                                           r"a parameter; valid: .*resistance"),
    (lambda d: d["robot"]["motor"].update(resistance=-1.0), r"robot\.motor: .*resistance"),
    (lambda d: d["robot"]["motor"].update(encoder_cpr=64.5), r"encoder_cpr must be a whole"),
    (lambda d: d["robot"].update(mass="heavy"), r"robot\.mass must be a number"),
    (lambda d: d["robot"]["build"].update(wheels=[{}, {}]), r"build\.wheels must be a list "
                                                            r"of 3"),
    (lambda d: d["robot"]["build"]["wheels"][1].update(motor_constant=-0.7),
     r"wheels\[1\].*motor_constant"),
    (lambda d: d.update(version=9), r"version 9; this code reads version 1"),
    (lambda d: d.update(format="ubot-gains"), r"format is 'ubot-gains'"),
])
def test_a_bad_robot_file_names_the_field(edit, message, tmp_path) -> None:
    data = robot_file.robot_to_dict(RobotParams())
    edit(data)
    path = tmp_path / "robot.json"
    path.write_text(json.dumps(data))
    with pytest.raises(robot_file.RobotFileError, match=message) as error:
        robot_file.read_robot_file(path)
    assert str(error.value).startswith(str(path))
    assert "\n" not in str(error.value)


@pytest.mark.slow
def test_the_full_plan_recovers_every_identifiable_parameter_within_ten_percent() -> None:
    hidden = experiment.hidden_robot(5)
    _, runner = experiment.sim_robot(hidden, seed=21)
    result = fit.fit_record(runner.run(experiment.CALIBRATION_PLAN), start=_off_design())
    truth = fit.truth_values(hidden)
    for name in IDENTIFIED:
        assert result.estimates[name].value == pytest.approx(truth[name], rel=0.10), name


def test_an_interval_holds_the_models_own_error_besides_the_noise() -> None:
    from ubot_env.sysid.fit import MODEL_ERROR_RELATIVE, Estimate, with_model_error

    noise_only = Estimate(0.2, 1.96 * 0.0005, "V·s/rad")
    widened = with_model_error("back_emf_2", noise_only)
    model_sd = MODEL_ERROR_RELATIVE["back_emf"] * 0.2
    assert widened.value == noise_only.value and widened.unit == noise_only.unit
    assert widened.ci95 == pytest.approx(1.96 * (0.0005**2 + model_sd**2) ** 0.5)
    assert with_model_error("wheel_radius_1", noise_only) == noise_only  # no model error
    assert with_model_error("com_y", Estimate(0.0, 0.0, "m")).ci95 > 0  # absolute there
