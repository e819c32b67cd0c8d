"""The identification experiment: what the robot is made to do, and running it over its link.

Everything goes through the robot's own link, as a team server would drive it (the online
tuning protocol's duty excitation, request ``D`` in docs/protocol.md), and the vision
feed; nothing reads the simulator's truth. So the same :func:`run_experiment` drives a
simulated robot in an :class:`~ubot_env.arena.Arena` (:func:`sim_robot`) or a real one
through ``fieldlink.FieldRobot``.

The plan (:data:`CALIBRATION_PLAN`):

* **Spin excitations** (all three wheels at the same duty, ``"+++"``): the robot turns on
  its spot. Steps at three amplitudes each way (the current limit, the back-EMF and the
  friction show at different speeds; each reversal crosses the gearbox backlash) and two
  PRBS sequences (a broad spectrum for the inertia, many reversals for the backlash).
  Their encoder counts are what the drive model is fitted to.
* **Straight moves** (``"+-0"``, ``"0+-"``, ``"-0+"``: two wheels drive, the third rolls
  sideways on its rollers), out and back: the robot's displacement seen by vision against
  its encoder counts gives each wheel's rolling radius; the spin's heading seen by vision
  against the encoders gives the vision latency.
* **Pings**: tuning requests ``G`` answered by ``K``, timed for the link's latency.

Each excitation ends with the wheels at duty 0 for ``tail`` s (the robot stands still,
motors shorted, the position loops still suspended), so vision sees it at rest before the
next one starts right away.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from controllers.config import FirmwareConfig
from controllers.tuning_client import DutyResponse
from controllers.tuning_frames import MAX_EXCITATION_DUTY, SHAPES
from teamserver.tuning_session import PERIOD_MS, LinkTuningSession, TuningLinkError
from ubot_env.arena import Arena
from ubot_env.link_params import LinkParams
from ubot_env.manufacturing import ManufacturingTolerances
from ubot_env.params import RobotParams

RETRIES = 3  # requests resent before giving up
START_TIMEOUT_MS = 300  # ms to wait for the robot's ``A`` (several link round trips)
PINGS = 20  # link round trips timed
FINAL_HOLD_MS = 1200  # ms; vision up to 1 s late (Sec. 3.2) sees the last tail
PING_STEP_MS = 2  # ms; time steps while waiting for a ping's answer


class RobotSilentError(TuningLinkError):
    """The robot does not answer on its link."""


@dataclass(frozen=True)
class Excitation:
    """One open-loop duty excitation (request D) and its still tail."""

    name: str
    wheels: str  # three of + - 0: "+++" spins, "+-0" drives along wheel 3's axle
    shape: str  # "step" or "prbs"
    amplitude: float  # duty
    duration: float  # s the duty runs (a step: the pulse)
    hold: float = 0.0  # s per PRBS bit
    seed: int = 1  # PRBS start state
    tail: float = 0.6  # s at duty 0 after it, still under the excitation

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"excitation {self.name}: shape must be one of {SHAPES}")
        if not abs(self.amplitude) <= MAX_EXCITATION_DUTY:
            raise ValueError(f"excitation {self.name}: |amplitude| must be <= "
                             f"{MAX_EXCITATION_DUTY}")
        if len(self.wheels) != 3 or set(self.wheels) - set("+-0"):
            raise ValueError(f"excitation {self.name}: wheels must be three of + - 0")

    @property
    def spin(self) -> bool:
        return self.wheels in ("+++", "---")

    @property
    def total(self) -> float:
        """s the robot is under this excitation."""
        return self.duration + self.tail

    def request(self) -> tuple[str, str, float, float, float, float, int]:
        """(wheels, shape, amplitude, duration, on, hold, seed) for request D: the duty
        runs ``duration`` s of the excitation's ``total``."""
        return (self.wheels, self.shape, self.amplitude, self.total, self.duration,
                self.hold, self.seed)


def _spin_steps(amplitudes: tuple[float, ...], pulse: float, tail: float) -> list[Excitation]:
    out = []
    for a in amplitudes:
        for sign, label in ((1, "cw"), (-1, "ccw")):
            out.append(Excitation(f"spin_{label}_{a:.2f}", "+++", "step", sign * a, pulse,
                                  tail=tail))
    return out


def _moves(amplitude: float, pulse: float, tail: float) -> list[Excitation]:
    out = []
    for wheels, back in (("+-0", "-+0"), ("0+-", "0-+"), ("-0+", "+0-")):
        out.append(Excitation(f"move_{wheels}", wheels, "step", amplitude, pulse, tail=tail))
        out.append(Excitation(f"move_{back}", back, "step", amplitude, pulse, tail=tail))
    return out


@dataclass(frozen=True)
class ExcitationPlan:
    """The whole experiment: its excitations in order, and the pings."""

    name: str
    excitations: tuple[Excitation, ...]
    pings: int = PINGS
    gap: float = 0.3  # s between excitations (position hold; pings go here)

    @property
    def experiment_id(self) -> str:
        """A hash of everything the robot is asked to do: logs of other plans are refused."""
        text = json.dumps(asdict(self), sort_keys=True)
        return f"{self.name}-{hashlib.sha256(text.encode()).hexdigest()[:12]}"

    @property
    def duration(self) -> float:
        """s on the robot, excitations, gaps and pings (each ping at most a round trip of
        ~0.1 s)."""
        return (sum(e.total for e in self.excitations) + self.gap * len(self.excitations)
                + 0.1 * self.pings + FINAL_HOLD_MS / 1000)

    def floor_extent(self, top_rim_speed: float = 1.72, robot_radius: float = 0.11) -> float:
        """Half-width of the square of floor the robot may use, m, from the plan alone: the
        robot's radius plus the farthest a straight move could carry it at the rim's top
        speed (m/s at full duty, linear in duty) with no braking, times √3 (two wheels at
        ±120° drive it at rim speed / cos 30°) and its out-and-back drift. Spins stay on
        their spot; the moves come back."""
        reach = 0.0
        for e in self.excitations:
            if not e.spin:
                reach = max(reach, abs(e.amplitude) * top_rim_speed / math.cos(math.pi / 6)
                            * (e.duration + 0.3))
        return robot_radius + 1.5 * reach

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> ExcitationPlan:
        return cls(name=data["name"], pings=int(data["pings"]), gap=float(data["gap"]),
                   excitations=tuple(Excitation(**e) for e in data["excitations"]))


CALIBRATION_PLAN = ExcitationPlan(
    "calibration",
    (*_spin_steps((0.15, 0.3, 0.5), 1.2, 0.6),
     Excitation("spin_prbs_a", "+++", "prbs", 0.4, 3.0, hold=0.1, seed=1, tail=0.6),
     Excitation("spin_prbs_b", "+++", "prbs", 0.25, 2.0, hold=0.06, seed=77, tail=0.6),
     *_moves(0.3, 0.5, 1.2)))

# A shorter plan for tests and quick looks: fewer steps, one PRBS, the same moves.
QUICK_PLAN = ExcitationPlan(
    "quick",
    (*_spin_steps((0.2, 0.5), 1.0, 0.5),
     Excitation("spin_prbs_a", "+++", "prbs", 0.4, 2.0, hold=0.1, seed=1, tail=0.5),
     *_moves(0.3, 0.5, 1.2)), pings=8)

PLANS = {p.experiment_id: p for p in (CALIBRATION_PLAN, QUICK_PLAN)}


# --- the records a run produces -------------------------------------------------------
@dataclass
class ExcitationRecord:
    """What one excitation gave: the robot's samples and when, on the team server's clock,
    the request went out and the robot's ``A`` came back."""

    index: int
    sent_ms: int
    started_ms: int  # the A frame's arrival
    response: DutyResponse


@dataclass
class ExperimentRecord:
    plan: ExcitationPlan
    excitations: list[ExcitationRecord] = field(default_factory=list)
    vision: list[tuple[int, int, float, float, float]] = field(default_factory=list)
    # (capture stamp ms, arrival ms, x, y, θ): every frame of this robot, server clock
    pings: list[tuple[int, int]] = field(default_factory=list)  # (sent ms, answered ms)
    firmware: dict = field(default_factory=dict)  # the robot's timing (task offsets)


# --- running it -----------------------------------------------------------------------
class ExperimentRunner:
    """Runs a plan on one robot through a :class:`LinkTuningSession`; vision frames come
    in through :meth:`on_frame` (capture stamp, arrival, pose)."""

    def __init__(self, session: LinkTuningSession, firmware: FirmwareConfig | None = None):
        self.session = session
        cfg = firmware if firmware is not None else FirmwareConfig()
        self.timing = {"period_ms": cfg.timing.period_ms, "tick_ms": cfg.timing.tick_ms,
                       "task_offsets": list(cfg.timing.task_offsets)}
        self.vision: list[tuple[int, int, float, float, float]] = []

    def on_frame(self, capture_ms: int, arrival_ms: int,
                 pose: tuple[float, float, float] | None) -> None:
        if pose is not None:
            self.vision.append((capture_ms, arrival_ms, *pose))

    def _now(self) -> int:
        return self.session._now()

    def wait_for_status(self, timeout_ms: int = 1000) -> None:
        """The robot must be talking before anything is asked of it."""
        client = self.session.client
        if not self.session._wait_for(lambda: client.status is not None, timeout_ms):
            raise RobotSilentError(f"the robot sent no status packet within {timeout_ms} ms: "
                                   "is it on, paired and on this port?")

    def ping(self) -> tuple[int, int]:
        tuning = self.session.client.tuning
        sent = self._now()
        tuning.gains.pop("w1", None)
        self.session._send(tuning.get_gains("w1"))
        # Fine steps: the round trip is a few tens of ms.
        while "w1" not in tuning.gains:
            if self._now() >= sent + START_TIMEOUT_MS:
                raise RobotSilentError("the robot did not answer a gains request (G) within "
                                       f"{START_TIMEOUT_MS} ms")
            self.session._advance(PING_STEP_MS)
        answered = self._now()
        self.session._advance(PERIOD_MS - (answered - sent) % PERIOD_MS)
        return sent, answered

    def excite(self, index: int, excitation: Excitation) -> ExcitationRecord:
        session, tuning = self.session, self.session.client.tuning
        session.client.clear_target()  # a command with a target aborts the excitation
        before, rejected = tuning.excitation, len(tuning.rejections)
        sent = self._now()
        for _ in range(RETRIES):
            sent = self._now()
            session._send(tuning.start_duty_excitation(*excitation.request()))
            end = sent + START_TIMEOUT_MS
            while (tuning.excitation is before and len(tuning.rejections) == rejected
                   and self._now() < end):
                session._advance(PING_STEP_MS)
            if tuning.excitation is not before or len(tuning.rejections) > rejected:
                break
        else:
            raise RobotSilentError(f"excitation {excitation.name}: the robot did not start it "
                                   "(no answer to request D: firmware without duty excitations?)")
        response = tuning.excitation
        if response is before:
            raise TuningLinkError(f"excitation {excitation.name} refused: "
                                  f"{tuning.rejections[-1]}")
        started = self._now()
        ok = session._wait_for(lambda: response.complete,
                               int(excitation.request()[3] * 1000) + START_TIMEOUT_MS)
        if not ok:
            raise RobotSilentError(f"excitation {excitation.name}: the robot stopped answering "
                                   f"({len(response.samples)} samples, no end frame)")
        if response.ended.reason != "done":
            raise TuningLinkError(f"excitation {excitation.name} ended early: "
                                  f"{response.ended.reason}")
        if response.lost_samples:
            raise TuningLinkError(f"excitation {excitation.name}: {response.lost_samples} "
                                  "samples lost on the link")
        return ExcitationRecord(index, sent, started, response)

    def run(self, plan: ExcitationPlan, progress: Callable[[str], None] | None = None
            ) -> ExperimentRecord:
        self.wait_for_status()
        record = ExperimentRecord(plan, firmware=self.timing)
        for _ in range(plan.pings):
            record.pings.append(self.ping())
        for i, excitation in enumerate(plan.excitations):
            if progress is not None:
                progress(f"{i + 1}/{len(plan.excitations)} {excitation.name}")
            record.excitations.append(self.excite(i, excitation))
            self.session.hold(int(plan.gap * 1000) // PERIOD_MS * PERIOD_MS)
        self.session.hold(FINAL_HOLD_MS)  # the last frames of the robot at rest come in late
        record.vision = list(self.vision)
        return record


# --- robots to run it on --------------------------------------------------------------
def hidden_robot(seed: int, design: RobotParams | None = None) -> RobotParams:
    """The robot ``--sim-random SEED`` calibrates: one build of ``design`` drawn from its
    documented manufacturing tolerances (``ubot_env.manufacturing``) with ``seed``. The
    fitting code never sees it: only what the robot sends back over its link."""
    design = design if design is not None else RobotParams()
    return design.drawn(np.random.default_rng(seed))


def sim_robot(robot: RobotParams, seed: int = 0, vision: str = "ssl",
              link: LinkParams | None = None) -> tuple[Arena, ExperimentRunner]:
    """``robot`` (built exactly as it says) alone on a simulated field, and a runner on its
    link and vision feed. It starts at the centre, facing +x."""
    exact = replace(robot, tolerances=ManufacturingTolerances.none())
    arena = Arena([exact], vision=vision, link=link)
    arena.reset(seed=seed, poses=[(0.0, 0.0, 0.0)])
    session = LinkTuningSession.for_arena(arena, 0)
    runner = ExperimentRunner(session, arena.firmware_configs[0])

    def listen(frame) -> None:
        runner.on_frame(frame.capture_ms, frame.arrival_ms, frame.robots[0])

    arena.frame_listeners.append(listen)
    return arena, runner
