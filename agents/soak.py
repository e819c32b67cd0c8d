"""The soak of the 2v2 env: many ticks of back-to-back matches, every tick and step checked.

``python -m ubot_cli.soak`` is the command line over :func:`soak`.

Checked at every 20 ms tick (``UbotSoccer2v2.tick_listeners``, before the referee can put
a ball back): every robot body and the ball inside the walls; the ball never inside a
robot body past its centre (tunnelling; deeper than ``tolerance_mm`` is counted as a
squeeze); robots never overlapping by more
than their flat fronts allow. At every step: observations, rewards and ``state()`` finite;
the client, link and firmware counters non-negative, no bad packet, lost write or busy
radio on the clean link, and the command and status rates as scheduled. Memory: traced
(``tracemalloc``) from the end of the first episode, its growth per episode bounded.
"""

from __future__ import annotations

import gc
import math
import os
import time
import tracemalloc
from dataclasses import dataclass, field

import numpy as np

from agents.registry import make_team
from agents.team import TeamSpec
from ubot_env.referee import TEAMS, MatchRules
from ubot_env.soccer import UbotSoccer2v2
from ubot_env.world import robot_outline

MAX_VIOLATIONS_KEPT = 20

@dataclass
class SoakReport:
    """What a soak found; ``violations`` counts each kind of failed check."""

    blue: str
    yellow: str
    ticks: int = 0
    steps: int = 0
    episodes: int = 0
    match_s: float = 0.0
    wall_s: float = 0.0
    goals: int = 0
    events: dict[str, int] = field(default_factory=dict)
    violations: dict[str, int] = field(default_factory=dict)
    first_violations: list[str] = field(default_factory=list)
    max_ball_penetration_mm: float = 0.0  # ball into a robot body (its true outline)
    max_robot_overlap_mm: float = 0.0  # two robots' circles, beyond their flat fronts
    min_wall_clearance_mm: float = math.inf  # any body to the nearest wall face
    commands_per_s: float = 0.0  # per robot
    statuses_per_s: float = 0.0  # per robot
    commands_skipped_busy: int = 0
    bad_frames: int = 0  # dropped or junk, at either end of every link
    writes_lost: int = 0
    memory_start_kib: float = 0.0
    memory_end_kib: float = 0.0
    memory_peak_kib: float = 0.0
    memory_growth_per_episode_kib: float = 0.0
    memory_top_growth: list[str] = field(default_factory=list)
    # Resident memory after each whole episode (cheap, so long soaks without tracemalloc,
    # which slows the env about tenfold, still show whether memory stays flat).
    rss_start_mib: float = 0.0  # after the second episode
    rss_end_mib: float = 0.0
    rss_growth_per_episode_kib: float = 0.0

    ball_squeezes: int = 0  # ticks with the ball deeper than the tolerance in a body

    @property
    def ok(self) -> bool:
        """No fault: a squeeze of the ball (see ``ball_squeezes``) is reported, not failed."""
        return not set(self.violations) - {"ball_squeeze"}


class SoakChecks:
    """The per-tick and per-step checks on one env (attached as a tick listener)."""

    def __init__(self, env: UbotSoccer2v2, report: SoakReport, tolerance_m: float) -> None:
        self.env, self.report, self.tol = env, report, tolerance_m
        world = env.arena.world
        f = env.field
        self.walls = np.array([f.wall_half_length, f.wall_half_width])
        self.ball_r = world.params.ball.radius
        rps = world.robot_params
        self.radius = np.array([rp.radius for rp in rps])
        self.front = np.array([rp.front_offset for rp in rps])
        self.half_face = np.sqrt(self.radius**2 - self.front**2)
        self.outlines = [np.array(robot_outline(rp)) for rp in rps]  # (k, 2) robot frame
        # Two flat fronts face to face may come this much closer than two circles would.
        cut = self.radius - self.front
        self.overlap_allowed = cut[:, None] + cut[None, :]
        self.last = None  # counters at the previous step, per robot
        self.commands = self.statuses = 0
        self.counted_ms = 0
        env.tick_listeners.append(self.on_tick)

    def flag(self, kind: str, detail: str) -> None:
        r = self.report
        r.violations[kind] = r.violations.get(kind, 0) + 1
        if len(r.first_violations) < MAX_VIOLATIONS_KEPT:
            r.first_violations.append(f"tick {r.ticks}: {kind}: {detail}")

    # --- every tick ------------------------------------------------------------------------
    def on_tick(self, env: UbotSoccer2v2) -> None:
        r = self.report
        r.ticks += 1
        world = env.arena.world
        poses = world.robot_poses()
        bx, by, _, _ = world.ball_state()
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        # Bodies inside the walls: the outlines' vertices, in the world.
        clearance = math.inf
        for i, outline in enumerate(self.outlines):
            xs = poses[i, 0] + c[i] * outline[:, 0] - s[i] * outline[:, 1]
            ys = poses[i, 1] + s[i] * outline[:, 0] + c[i] * outline[:, 1]
            clearance = min(clearance, self.walls[0] - np.abs(xs).max(),
                            self.walls[1] - np.abs(ys).max())
        ball_clear = min(self.walls[0] - abs(bx), self.walls[1] - abs(by)) - self.ball_r
        clearance = min(clearance, ball_clear)
        r.min_wall_clearance_mm = min(r.min_wall_clearance_mm, 1000 * clearance)
        if clearance < -self.tol or not math.isfinite(clearance):
            self.flag("outside_walls", f"clearance {1000 * clearance:.1f} mm, ball "
                      f"({bx:.3f}, {by:.3f}), robots {np.round(poses[:, :2], 3).tolist()}")
        # Ball into a body: the signed distance to the circle cut flat at the front.
        dx, dy = bx - poses[:, 0], by - poses[:, 1]
        u, v = c * dx + s * dy, -s * dx + c * dy
        ahead = u > self.front
        inside_dist = np.minimum(self.radius - np.hypot(u, v), self.front - u)
        face = np.hypot(u - self.front, v - np.clip(v, -self.half_face, self.half_face))
        outside_dist = np.where(ahead, face, np.hypot(u, v) - self.radius)
        inside = (np.hypot(u, v) < self.radius) & ~ahead
        dist = np.where(inside, -inside_dist, outside_dist)
        penetration = float((self.ball_r - dist).max())
        r.max_ball_penetration_mm = max(r.max_ball_penetration_mm, 1000 * penetration)
        if penetration > self.tol:
            # Deeper than the tolerance: a squeeze (robots pinching the ball in pymunk's
            # soft contacts), counted; past the ball's centre it would be a tunnel.
            r.ball_squeezes += 1
            k = int((self.ball_r - dist).argmax())
            kind = "ball_tunnel" if penetration > self.ball_r else "ball_squeeze"
            self.flag(kind, f"{1000 * penetration:.1f} mm into robot {k} (ball at "
                      f"{1000 * u[k]:.1f}, {1000 * v[k]:.1f} mm in its frame, ball "
                      f"({bx:.3f}, {by:.3f}), dribbler {world.dribbler[k]:.2f})")
        # Robots through each other: circle overlap beyond what the flat fronts allow.
        d = np.hypot(poses[:, None, 0] - poses[None, :, 0], poses[:, None, 1] - poses[None, :, 1])
        overlap = self.radius[:, None] + self.radius[None, :] - d
        np.fill_diagonal(overlap, -np.inf)
        worst = float(overlap.max())
        r.max_robot_overlap_mm = max(r.max_robot_overlap_mm, 1000 * worst)
        if (overlap > self.overlap_allowed + self.tol).any():
            self.flag("robots_overlap", f"{1000 * worst:.1f} mm")

    # --- every step ------------------------------------------------------------------------
    def on_step(self, obs: dict, rewards: dict, duration_ms: int) -> None:
        env = self.env
        values = [*obs.values(), np.fromiter(rewards.values(), float), env.state()]
        if not all(np.isfinite(x).all() for x in values):
            self.flag("non_finite", "in observations, rewards or state()")
        arena = env.arena
        now = []
        for client, link, fw in zip(arena.clients, arena.links, arena.firmwares, strict=True):
            cc, fc = client.counters, fw.counters
            numbers = [cc.commands_sent, cc.commands_skipped_busy, cc.statuses, cc.ball_resends,
                       link.to_robot.bytes_sent, link.to_server.bytes_sent, fc.junk_bytes,
                       client.parser.junk_bytes, fc.overruns, fc.missed_ticks,
                       fc.vision_applied, *fc.vision_ignored.values(), *fc.frames_ok.values()]
            if min(numbers) < 0:
                self.flag("negative_counter", f"robot {client.robot_id}: {numbers}")
            bad = (sum(fc.frames_dropped.values()) + fc.junk_bytes
                   + sum(client.parser.dropped.values()) + client.parser.junk_bytes)
            lost = link.to_robot.writes_lost + link.to_server.writes_lost
            now.append((cc.commands_sent, cc.statuses, cc.commands_skipped_busy, bad, lost,
                        fc.overruns))
        if self.last is not None:
            last = self.last
            fresh = any(n[0] < p[0] or n[1] < p[1] for n, p in zip(now, last, strict=True))
            if not fresh:  # no goal restart inside this step: counters carried on
                self.commands += sum(n[0] - p[0] for n, p in zip(now, last, strict=True))
                self.statuses += sum(n[1] - p[1] for n, p in zip(now, last, strict=True))
                self.counted_ms += duration_ms
                for k, kind in ((2, "commands_skipped_busy"), (3, "bad_frames"),
                                (4, "writes_lost"), (5, "scheduler_overruns")):
                    grew = sum(n[k] - p[k] for n, p in zip(now, last, strict=True))
                    if grew:
                        self.flag(kind, f"+{grew} this step")
                        if hasattr(self.report, kind):
                            setattr(self.report, kind, getattr(self.report, kind) + grew)
        self.last = now
        report = self.report
        if self.counted_ms:
            per = 4 * self.counted_ms / 1000.0
            report.commands_per_s = self.commands / per
            report.statuses_per_s = self.statuses / per

    def new_episode(self) -> None:
        self.last = None


def _resident_bytes() -> int:
    """This process's resident set size (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):  # pragma: no cover - not Linux
        return 0


def soak(blue: str = "random", yellow: str = "random", ticks: int = 1_000_000,
         duration_s: float = 120.0, seed: int = 0, vision: str = "ssl",
         tolerance_mm: float = 5.0, max_growth_kib: float = 16.0,
         trace_memory: bool = True, progress=None, on_episode=None) -> SoakReport:
    """Play ``blue`` against ``yellow`` back to back until ``ticks`` match ticks have run."""
    env = UbotSoccer2v2(rules=MatchRules(duration_s=duration_s), vision=vision)
    report = SoakReport(blue, yellow)
    checks = SoakChecks(env, report, tolerance_mm / 1000.0)
    teams = {"blue": make_team(blue), "yellow": make_team(yellow)}
    memory: list[int] = []
    rss: list[int] = []
    snapshot = None
    start = time.perf_counter()
    episode = 0
    while report.ticks < ticks:
        obs, _ = env.reset(seed=seed + episode)
        for k, team in enumerate(TEAMS):
            teams[team].reset(TeamSpec.of(env, team), (seed + episode) * 2 + k)
        checks.new_episode()
        while env.agents and report.ticks < ticks:
            actions = {}
            for team, policy in teams.items():
                actions.update(policy.act({a: o for a, o in obs.items() if a.startswith(team)}))
            t0 = env.arena.time_ms
            obs, rewards, _, _, infos = env.step(actions)
            report.steps += 1
            checks.on_step(obs, rewards, env.arena.time_ms - t0)
            for event in infos["blue_0"]["events"]:
                report.events[event.kind] = report.events.get(event.kind, 0) + 1
            if progress is not None and report.steps % 50 == 0:
                progress(report.ticks)
        complete = not env.agents  # a soak that stops mid-match measures no memory there
        report.episodes += 1
        episode += 1
        report.goals = report.events.get("goal", 0)
        report.match_s = report.ticks * env.tick_ms / 1000.0
        report.wall_s = time.perf_counter() - start
        if on_episode is not None:
            on_episode(report)
        if complete and episode >= 2:
            gc.collect()
            rss.append(_resident_bytes())
            report.rss_start_mib = rss[0] / 2**20
            report.rss_end_mib = rss[-1] / 2**20
            report.rss_growth_per_episode_kib = (rss[-1] - rss[0]) / 1024 / max(1, len(rss) - 1)
        if trace_memory and complete:
            gc.collect()  # live memory, not cyclic garbage the collector has yet to visit
            # Tracing starts after the first episode (imports, caches, JIT warm); the
            # reference is the end of the second, when the traced set holds one whole
            # episode's env (the first one's, allocated before tracing, is not seen going).
            if episode == 1:
                tracemalloc.start(1)
            elif snapshot is None:
                snapshot = tracemalloc.take_snapshot()
                memory.append(tracemalloc.get_traced_memory()[0])
            else:
                memory.append(tracemalloc.get_traced_memory()[0])
    report.match_s = report.ticks * env.tick_ms / 1000.0
    report.wall_s = time.perf_counter() - start
    if trace_memory and snapshot is not None:
        end = tracemalloc.take_snapshot()
        report.memory_peak_kib = tracemalloc.get_traced_memory()[1] / 1024
        tracemalloc.stop()
        report.memory_start_kib = memory[0] / 1024
        report.memory_end_kib = memory[-1] / 1024
        spans = max(1, len(memory) - 1)
        report.memory_growth_per_episode_kib = (memory[-1] - memory[0]) / 1024 / spans
        report.memory_top_growth = [str(s) for s in
                                    end.compare_to(snapshot, "lineno")[:3]]
        if len(memory) > 2 and report.memory_growth_per_episode_kib > max_growth_kib:
            report.violations["memory_growth"] = 1
            report.first_violations.append(
                f"memory grew {report.memory_growth_per_episode_kib:.1f} KiB per episode "
                f"(limit {max_growth_kib})")
    return report
