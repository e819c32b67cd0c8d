"""Faults (issue 9): bursts of loss, a link that dies, vision outages, vision later than the
packet's age field, jitter; under each the robot degrades gracefully and never runs away."""

import math

import numpy as np
import pytest

from controllers.packets import VALID_VISION, decode_command
from controllers.param_checks import ParameterError
from ubot_env.arena import Arena
from ubot_env.bluetooth_link import BluetoothLink, LinkChannel, LinkParams
from ubot_env.faults import fault_catalogue, faulted_move, run_fault
from ubot_env.vision import VisionProfile, VisionServer

PACKET = b"$+0450-0100+090+0000+0000+000000990."


def test_bursts_lose_in_runs_at_the_chains_stationary_rate():
    p = LinkParams(burst_start=0.02, burst_end=0.1, loss=0.0)
    ch = LinkChannel(p, np.random.default_rng(0))
    lost = []
    for k in range(20_000):
        before = ch.writes_lost
        ch.send(k * 20_000, PACKET)
        lost.append(ch.writes_lost > before)
    lost = np.asarray(lost)
    assert lost.mean() == pytest.approx(p.mean_loss, abs=0.03)  # 1/6
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0])))[::2]
    assert runs.mean() == pytest.approx(1 / p.burst_end, rel=0.2)  # 10 writes per burst


def test_a_link_dies_after_its_time_in_both_directions_and_a_reset_revives_it():
    link = BluetoothLink(LinkParams(dies_after_ms=100, jitter_ms=0), np.random.default_rng(0))
    link.to_robot.send(1_000_000, PACKET)  # the first write starts the clock
    link.to_server.send(1_050_000, PACKET)
    assert link.alive
    link.to_robot.send(1_100_000, PACKET)
    link.to_server.send(1_100_000, PACKET)
    assert not link.alive
    assert link.to_robot.receive(10**9) == PACKET and link.to_server.receive(10**9) == PACKET
    link.reset()
    assert link.alive
    link.to_server.send(5_000_000, PACKET)
    assert link.to_server.receive(10**10) == PACKET


@pytest.mark.parametrize(("field", "value"), [("burst_start", 1.5), ("burst_loss", -0.1),
                                              ("dies_after_ms", -1), ("dies_after_ms", 1.5)])
def test_bad_fault_values_fail_at_construction(field, value):
    with pytest.raises(ParameterError, match=f"LinkParams.{field}"):
        LinkParams(**{field: value})
    with pytest.raises(ParameterError, match="burst_end"):
        LinkParams(burst_start=0.1, burst_end=0.0)
    with pytest.raises(ParameterError, match="VisionProfile.outage_ms"):
        VisionProfile(outage_start_ms=0, outage_ms=-5)


def test_a_vision_outage_delivers_nothing_in_its_window():
    profile = VisionProfile(outage_start_ms=1000, outage_ms=2000, frame_drop=0.0, jitter_ms=0)
    server = VisionServer(profile, 1, np.random.default_rng(0))
    server.reset(500)
    captured = []
    for now in range(500, 5000):
        server.capture(now, np.zeros((1, 3)), (0.0, 0.0))
        captured += [f.capture_ms for f in server.poll(now)]
    assert captured and not any(1500 <= t < 3500 for t in captured)
    assert any(t < 1500 for t in captured) and any(t >= 3500 for t in captured)
    assert server.frames_blacked_out == 120  # 2 s at 60 fps


def test_frames_older_than_the_age_field_are_never_sent_and_the_robot_drives_on_odometry():
    arena = Arena(1, vision=VisionProfile(latency_ms=1200, jitter_ms=0), link=LinkParams())
    sent = []
    arena.links[0].to_robot.taps.append(lambda now_us, data: sent.append(data))
    arena.reset(seed=0, poses=[(-0.25, 0.0, 0.0)])
    arena.clients[0].set_target(0.25, 0.0, 0.0)
    arena.run_ms(3000)
    commands = [decode_command(d) for d in sent]
    assert arena.latest_frame is not None  # frames do reach the team server...
    assert commands and not any(c.validity & VALID_VISION for c in commands)  # ...never sent
    assert arena.firmwares[0].counters.vision_applied == 0
    x, y, _ = arena.world.robot_pose(0)
    assert math.hypot(x - 0.25, y) < 0.05


def test_a_dead_link_with_the_watchdog_stops_the_robot_and_without_it_holds_the_target():
    by_name = {f.name: f for f in fault_catalogue()}
    for name, reaches in (("dead link", True), ("dead link + watchdog", False)):
        fault = by_name[name]
        arena = Arena(1, vision=fault.vision, link=fault.link, firmware=fault.firmware)
        move = faulted_move(arena, 4.0, 0.0, 0.0, seed=3, timeout_ms=6000)
        fw = arena.firmwares[0]
        assert not arena.links[0].alive
        assert fw.motors_stopped == (not reaches)
        if reaches:  # the last command finished on odometry alone: near, not exactly there
            assert move.final_error < 0.3, name
        if not reaches:  # stopped on the way: still, and on its path
            assert fw.motor_duties == (0.0, 0.0, 0.0)
            assert math.hypot(*arena.world.robot_velocity(0)[:2]) < 1e-3
            assert move.final_error > 1.0 and move.max_path_error < 0.1


@pytest.mark.parametrize("fault", fault_catalogue(), ids=lambda f: f.name)
def test_under_every_fault_the_robot_never_runs_away(fault):
    result = run_fault(fault, tries=1, seed=4)
    s = result.summary()
    assert s["finite"] == 1.0
    assert s["short_path_error"] < 0.15 and s["long_path_error"] < 0.25
    if "watchdog" not in fault.name:  # every other fault still gets there
        assert s["short_reached"] == 1 and s["long_reached"] == 1
        assert s["short_final_error"] < 0.1 and s["long_final_error"] < 0.15


@pytest.mark.slow
@pytest.mark.parametrize("fault", fault_catalogue("lab"), ids=lambda f: f.name)
def test_under_every_fault_with_lab_vision_the_robot_never_runs_away(fault):
    s = run_fault(fault, tries=8, seed=1).summary()
    assert s["finite"] == 1.0
    # Corrupted bytes that stay digits pass the paper's checksum-free packets: a flipped
    # age digit can place a late lab frame 0.8 s off, and the fused pose is out by up to
    # a metre until vision puts it right (docs/reliability.md). It still comes back.
    path_bound = 1.5 if "corruption" in fault.name else 0.3
    assert max(s["short_path_error"], s["long_path_error"]) < path_bound
    if "watchdog" not in fault.name:
        assert max(s["short_final_error"], s["long_final_error"]) < 0.25
    if "dead" not in fault.name and "late" not in fault.name:
        # A dead link ends on odometry, and frames later than the packet's 999 ms age are
        # never sent: on odometry alone a 4 m move may end over 50 mm off (the paper's
        # drift: up to 100 mm in 10 s).
        assert s["short_reached"] == 8 and s["long_reached"] >= 7
