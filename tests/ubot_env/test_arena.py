"""The robot in the loop: the unpatched firmware on the sim HAL, radios, vision, fusion."""

import inspect
import math

import numpy as np
import pytest

import controllers.firmware
from controllers import Firmware, FirmwareConfig
from controllers.config import Timing
from ubot_env.arena import Arena
from ubot_env.bluetooth_link import LinkParams
from ubot_env.section4 import fusion_trace
from ubot_env.sim_hal import ENCODER_MASK


def _drive(arena, target, ms):
    arena.clients[0].set_target(*target)
    arena.run_ms(ms)
    return arena.world.robot_pose(0)


def test_the_firmware_is_the_controllers_module_unpatched():
    arena = Arena(2)
    for fw in arena.firmwares:
        assert type(fw) is Firmware is controllers.firmware.Firmware
    # Nothing in the class was replaced from outside its own module.
    for name, member in vars(Firmware).items():
        func = getattr(member, "fget", member)
        if inspect.isfunction(func):
            assert func.__module__ == "controllers.firmware", name
            assert inspect.getsourcefile(func) == inspect.getsourcefile(controllers.firmware)


def test_robots_boot_at_their_own_phase_and_keep_their_own_clock():
    arena = Arena(4)
    arena.reset(seed=3)
    assert len(set(arena.boot_ms)) > 1  # not in lockstep
    arena.run_ms(100)
    for hal, boot in zip(arena.hals, arena.boot_ms, strict=True):
        assert hal.millis() == arena.time_ms - boot


def test_the_sim_hal_hands_the_firmware_16_bit_encoder_registers():
    arena = Arena(1)
    arena.reset(seed=0, poses=[(0.0, 0.0, 0.0)])
    _drive(arena, (1.0, 0.0, 0.0), 1500)
    counts = arena.world.encoder_counts(0)
    assert arena.hals[0].read_encoders() == tuple(c & ENCODER_MASK for c in counts)
    assert max(abs(c) for c in counts) > 1000


def test_a_robot_with_a_dead_link_holds_its_last_commanded_pose():
    arena = Arena(1, vision="ssl")
    arena.reset(seed=1, poses=[(-1.0, 0.0, 0.0)])
    _drive(arena, (0.5, 0.3, 0.5), 300)  # under way when the radio dies
    arena.links[0].alive = False
    arena.clients[0].set_target(-1.5, -1.0, 0.0)  # never arrives
    arena.run_ms(4000)
    x, y, theta = arena.world.robot_pose(0)
    assert math.hypot(x - 0.5, y - 0.3) < 0.05 and abs(theta - 0.5) < math.radians(3)
    arena.run_ms(3000)  # and stays there
    assert math.dist(arena.world.robot_pose(0)[:2], (x, y)) < 0.005


def test_a_new_command_overwrites_the_one_in_progress():
    arena = Arena(1, vision="ssl")
    arena.reset(seed=2, poses=[(-1.0, 0.0, 0.0)])
    _drive(arena, (1.5, 0.0, 0.0), 500)
    x, y, _ = _drive(arena, (-1.0, 1.0, 0.0), 4000)
    assert math.hypot(x + 1.0, y - 1.0) < 0.05


@pytest.mark.parametrize(("vision", "moving_bound", "still_bound"),
                         [("lab", 0.15, 0.010), ("ssl", 0.05, 0.010)])
def test_fused_pose_error_stays_within_bounds(vision, moving_bound, still_bound):
    """The robot's own pose estimate against the truth (when its encoders were read) over a
    4 m move at full speed."""
    trial = fusion_trace(vision, seed=5)
    tr = trial.trace
    err = np.hypot(*(tr["fused"][:, :2] - tr["then"][:, :2]).T)
    moving = tr["t"] < trial.reached_s
    assert err[moving].max() < moving_bound
    assert err[tr["t"] > trial.reached_s + 1.0].max() < still_bound
    # Dead reckoning alone, in the same run, never gets the vision back.
    odo = np.hypot(*(tr["odometry"][:, :2] - tr["then"][:, :2]).T)
    assert odo[-1] > err[-1]


def test_lost_and_corrupted_packets_degrade_gracefully():
    arena = Arena(1, vision="ssl", link=LinkParams(loss=0.3, corruption=0.002))
    arena.reset(seed=4, poses=[(-1.0, -0.5, 0.0)])
    x, y, _ = _drive(arena, (1.0, 0.5, 1.0), 5000)
    assert math.hypot(x - 1.0, y - 0.5) < 0.05
    counters = arena.firmwares[0].counters
    assert sum(counters.frames_dropped.values()) > 0 and counters.frames_ok["command"] > 100
    assert arena.links[0].to_robot.writes_lost > 30


def test_same_seed_same_closed_loop_run():
    runs = []
    for _ in range(2):
        arena = Arena(2, vision="lab", link=LinkParams(loss=0.1))
        arena.reset(seed=9, poses=[(-1.0, 0.0, 0.0), (1.0, 0.0, math.pi)])
        arena.clients[0].set_target(0.5, 0.5, 1.0)
        arena.clients[1].set_target(-0.5, -0.5, 0.0)
        arena.run_ms(2000)
        runs.append((arena.true_poses(), [fw.pose for fw in arena.firmwares]))
    assert np.array_equal(runs[0][0], runs[1][0]) and runs[0][1] == runs[1][1]


def _step_naively(arena, substeps):
    """Arena.step without its skipping: every part called at every substep."""
    world, vision = arena.world, arena.vision
    for _ in range(substeps):
        now = world.time_ms
        for frame in vision.poll(now):
            arena.latest_frame = frame
            for listener in arena.frame_listeners:
                listener(frame)
            for client, pose in zip(arena.clients, frame.robots, strict=True):
                client.on_vision(frame.capture_ms, pose)
        for client in arena.clients:
            client.update(now)
        for fw, boot, config in zip(arena.firmwares, arena.boot_ms, arena.firmware_configs,
                                    strict=True):
            since = now - boot
            if since >= 0 and since % config.timing.tick_ms == 0:
                fw.tick()
        vision.capture(now, arena.true_poses(), world.ball_state()[:2])
        world.step(1)


def _recorded_run(step):
    """A busy, lossy run of three robots driven through ``step(arena, substeps)``; returns
    every radio write (channel, µs, bytes), every vision frame and the states along the way."""
    slow_ticks = FirmwareConfig(timing=Timing(tick_ms=4, task_offsets=(0, 1, 1, 2, 2, 3, 4, 4)))
    arena = Arena(3, vision="lab", link=LinkParams(loss=0.05, corruption=0.002, jitter_ms=7),
                  firmware=[FirmwareConfig(), slow_ticks, FirmwareConfig()], command_rate=45)
    writes, frames, states = [], [], []
    arena.frame_listeners.append(frames.append)
    for i, link in enumerate(arena.links):
        for name, channel in (("to_robot", link.to_robot), ("to_server", link.to_server)):
            channel.taps.append(lambda now_us, data, tag=(i, name):
                                writes.append((tag, now_us, data)))
    chunks = [1, 3, 10, 7, 2, 1, 13]
    for episode, seed in enumerate((5, 6)):
        arena.reset(seed=seed, poses=[(-1.0, 0.0, 0.0), (0.5, 0.5, 1.0), (1.0, -0.5, 3.0)],
                    ball=(-0.7, 0.0))
        client = arena.clients
        client[0].set_ball(dribbler=9, kick="on_ball", kick_force=6)
        for k in range(250):
            if k % 9 == 0:
                client[k % 3].set_target(0.4 * math.cos(k), 0.3 * math.sin(k), 0.1 * k)
            if k == 40:
                client[2].set_ball(kick="now", kick_force=9)
            if k == 60 and episode == 1:
                client[1].clear_target()
                client[1].send_raw(client[1].tuning.start_step_test("w2", 0.5, 0.4))
            step(arena, chunks[k % len(chunks)])
            states.append((arena.time_ms, arena.true_poses().tobytes(),
                           [fw.pose for fw in arena.firmwares],
                           [(c.status, c.status_ms, c.counters, c.vision) for c in client]))
        states.append([c.tuning.response for c in client])
    return writes, frames, states


def test_skipping_what_is_not_due_changes_nothing():
    """Every packet at the same µs, every frame, every pose bit for bit: Arena.step's
    skipping (idle clients, the vision server between its instants, a shared tick plan)
    is the same as calling every part at every substep."""
    fast = _recorded_run(lambda arena, n: arena.step(n))
    naive = _recorded_run(_step_naively)
    writes, frames, states = fast
    assert len(writes) > 1000 and len(frames) > 100 and states[-1][1] is not None
    assert fast == naive
