"""UbotPidTuning: the official checker, seeding, the tuning protocol as its only way in, a
small search, and (slow) the committed tuned gains against the paper and the defaults."""

import dataclasses
import json
import math
import traceback

import gymnasium
import numpy as np
import optuna
import pytest
from gymnasium.utils.env_checker import check_env

import ubot_env  # noqa: F401  (registers the ids)
from controllers import FirmwareConfig
from controllers.config import Gains
from controllers.param_checks import ParameterError
from controllers.pid import Pid
from ubot_env.shipped import TUNED_GAINS
from ubot_env.tuning.env import GainSpace, MoveExperiment, RobotVariation, UbotPidTuning
from ubot_env.tuning.search import evaluate, objective
from ubot_env.world import World

QUICK_MOVES = MoveExperiment(heading_offsets=(0.0, 90.0), repeats=1)


def default_action(env):
    space = env.unwrapped.gain_space
    return space.action_from_values(space.values_of(Gains()))


@pytest.mark.parametrize("mode", ["wheel", "position"])
def test_check_env(mode):
    env = UbotPidTuning(mode=mode, moves=QUICK_MOVES)
    check_env(env, skip_render_check=True)


def test_registered_id_and_spaces():
    env = gymnasium.make("UbotPidTuning-v0", mode="all")
    assert env.action_space.shape == (9,)
    assert env.observation_space.shape == (24,)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (24,) and not obs.any()  # nothing measured yet


def test_reset_seed_reproduces_exactly():
    env = UbotPidTuning(mode="position", moves=QUICK_MOVES)
    action = default_action(env)
    runs = []
    for _ in range(2):
        env.reset(seed=5)
        obs, reward, terminated, truncated, info = env.step(action)
        runs.append((obs, reward, info["terms"]))
    assert np.array_equal(runs[0][0], runs[1][0]) and runs[0][1] == runs[1][1]
    assert runs[0][2] == runs[1][2]
    env.reset(seed=6)
    assert env.step(action)[1] != runs[0][1]  # another seed, other noise


def test_episode_ends_after_its_experiments():
    env = UbotPidTuning(mode="wheel", experiments_per_episode=2)
    env.reset(seed=0)
    assert env.step(default_action(env))[2:4] == (False, False)
    assert env.step(default_action(env))[2:4] == (True, False)


def test_gain_space_round_trip_and_ranges():
    space = GainSpace("all")
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = rng.uniform(-1, 1, len(space.names)).astype(np.float32)
        back = space.action_from_values(space.values_from_action(action))
        assert np.allclose(back, action, atol=1e-5)
    values = space.values_from_action(np.ones(len(space.names)))
    gains = space.gains(values)
    assert gains["w1"] == gains["w2"] == gains["w3"] and gains["x"] == gains["y"]
    assert gains["x"].kp == pytest.approx(12.0)
    assert gains["x"].tf == Gains().x.tf  # what the space does not search stays the default
    # The defaults lie inside the ranges, so the search can start from them.
    defaults = space.values_of(Gains())
    assert space.gains(space.values_from_action(space.action_from_values(defaults)))["x"].kp \
        == pytest.approx(Gains().x.kp)


def test_the_set_point_shaping_is_searched_and_flashed_at_boot():
    env = UbotPidTuning(mode="position", moves=QUICK_MOVES, shaping=True)
    space = env.gain_space
    assert space.names[-2:] == ("shaping.max_acceleration", "shaping.max_deceleration")
    assert env.action_space.shape == (len(space.names),)
    env.reset(seed=1)
    values = space.values_of(Gains())
    assert values["shaping.max_acceleration"] == FirmwareConfig().limits.max_acceleration
    values["shaping.max_acceleration"] = 0.4
    _, cost, info = env.run_experiment(space.gains(values), space.limits(values))
    assert info["limits"]["max_acceleration"] == 0.4 and math.isfinite(cost)
    assert env.arena.firmwares[0].config.limits.max_acceleration == 0.4
    assert not GainSpace("wheel", shaping=True).shaping  # no position loops, no shaping


def test_bad_configuration_names_the_field():
    with pytest.raises(ParameterError, match="mode"):
        UbotPidTuning(mode="wheels")
    with pytest.raises(ParameterError, match="MoveExperiment.repeats"):
        MoveExperiment(repeats=0)
    with pytest.raises(ParameterError, match="RobotVariation.mass"):
        RobotVariation(mass=(3.0, 2.0))
    with pytest.raises(ParameterError, match="experiments_per_episode"):
        UbotPidTuning(experiments_per_episode=0)


def test_randomised_robots_differ_by_seed():
    env = UbotPidTuning(mode="wheel", variation=RobotVariation(randomise=True))
    masses = {env.reset(seed=s)[1]["robot"]["mass"] for s in range(3)}
    assert len(masses) == 3


class FirmwareGuard:
    """Stands in for a robot's firmware: the arena may tick it; nothing may look inside."""

    def __init__(self, firmware):
        self.tick = firmware.tick

    def __getattr__(self, name):
        raise AssertionError(f"something reached into the firmware: .{name}")


@pytest.mark.pure_python  # spies on Pid.set_gains and RobotClient.send_raw
def test_the_tuning_protocol_is_the_only_way_in(monkeypatch):
    env = UbotPidTuning(mode="all", moves=QUICK_MOVES)
    env.reset(seed=1)
    real = env.arena.firmwares
    env.arena.firmwares = [FirmwareGuard(fw) for fw in real]  # the arena re-plans its ticks
    sent = []
    client = env.arena.clients[0]
    raw = client.send_raw
    monkeypatch.setattr(client, "send_raw", lambda data: (sent.append(data), raw(data)))
    set_by = []
    original = Pid.set_gains

    def spy(self, gains):
        set_by.append([frame.name for frame in traceback.extract_stack()])
        original(self, gains)

    monkeypatch.setattr(Pid, "set_gains", spy)
    for name in ("robot_pose", "robot_velocity"):  # the truth is not the team server's
        monkeypatch.setattr(World, name, lambda *a, **k: pytest.fail("read the true pose"))
    action = np.linspace(-0.8, 0.8, 9).astype(np.float32)
    obs, reward, *_, info = env.step(action)
    assert "failure" not in info and math.isfinite(reward)
    # Every gain change inside the robot came from a tuning frame it received ...
    assert set_by and all("handle" in stack and "_handle_tuning_request" in stack
                          for stack in set_by)
    # ... and the env wrote only tuning frames itself (commands go through the client).
    assert sent and all(frame.startswith(b"!") for frame in sent)
    ops = {frame[1:2] for frame in sent}
    assert ops <= {b"S", b"T", b"G"} and {b"S", b"T"} <= ops
    wanted = env.gain_space.gains(env.gain_space.values_from_action(action))
    for loop, gains in wanted.items():
        assert real[0].gains(loop) == gains  # the robot runs what the action said
    assert info["tuning_frames_sent"] == len(sent)


def test_a_small_search_beats_the_default():
    env = UbotPidTuning(mode="wheel")
    seeds = (0,)
    default_cost, _ = evaluate(env, {}, seeds)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=0))
    study.optimize(objective(env, seeds), n_trials=30)
    assert study.best_value < 0.95 * default_cost
    best = study.best_trial.user_attrs["gains"]
    assert set(best) == {"w1", "w2", "w3"}


def test_the_tuned_gains_file_loads():
    data = json.loads(TUNED_GAINS.read_text())
    config = FirmwareConfig.from_dict(data)  # what from_file does with the file's table
    # The search flashes gains and set-point shaping; every other limit stays the default.
    assert set(data) == {"gains", "limits"}
    assert set(data["limits"]) == {"max_acceleration", "max_deceleration"}
    assert config.gains != Gains()
    default = FirmwareConfig().limits
    assert config.limits.max_acceleration == data["limits"]["max_acceleration"]
    assert config.limits.max_deceleration == data["limits"]["max_deceleration"]
    assert dataclasses.replace(config.limits, max_acceleration=default.max_acceleration,
                               max_deceleration=default.max_deceleration) == default


@pytest.mark.slow
def test_tuned_gains_beat_the_default_and_meet_the_paper():
    from ubot_env.tuning.report import section4_result

    tuned = section4_result("searched", FirmwareConfig.from_file(TUNED_GAINS),
                            seed=7)
    default = section4_result("default", FirmwareConfig(), seed=7)
    assert tuned.summary.meets_paper
    assert tuned.cost < default.cost
    # Faster than the defaults, never faster than the drive allows (ubot_env.envelope).
    from ubot_env.section4 import physical_envelope

    short, long = physical_envelope()[1]
    assert short.reach_s < tuned.summary.short_time < default.summary.short_time
    assert long.reach_s < tuned.summary.long_time
    # ... and the classical SIMC gains, identified over the link as the script does, by a
    # clear margin (2.43 against 4.36 in docs/tuning.md)
    from ubot_env.tuning.classical import classical_gains

    env = UbotPidTuning(mode="all")
    env.reset(seed=0)
    simc_gains, _ = classical_gains(env.session, "simc", env.gain_space.loops)
    simc = section4_result("simc", FirmwareConfig().with_gains(**simc_gains), seed=7)
    assert tuned.cost < 0.95 * simc.cost


@pytest.mark.slow
def test_the_script_searches_resumes_and_reports(tmp_path):
    from ubot_cli.tune_pid import main

    args = ["--mode", "wheel", "--trials", "6", "--seeds", "1", "--workers", "1",
            "--report-tries", "2", "--out", str(tmp_path)]
    main(args)
    config = FirmwareConfig.from_file(tmp_path / "best_gains.json")
    assert config.gains.w1 == config.gains.w2
    report = (tmp_path / "report.md").read_text()
    assert "searched" in report and "classical (SIMC)" in report
    main([*args[:3], "8", *args[4:], "--no-report"])  # the same study, resumed
    study = optuna.load_study(study_name="ubot-wheel-lab",
                              storage=f"sqlite:///{tmp_path / 'study.db'}")
    assert len(study.trials) >= 8
