"""Classical PID tuning of the U-bot's six loops: identify each loop's plant from a step
response, then apply SIMC or Ziegler–Nichols rules. Needs the ``tune`` extra
(python-control and scipy): ``pip install -e ".[tune]"``.

The plants, as the robot's own step tests show them over the link (Sec. 3.3):

- **Wheel loops** (duty → rim speed): first order plus dead time (FOPDT),
  ``G(s) = K·e^(−θs)/(τs + 1)``. Identified by an open-loop bump test: the loop's gains are
  set to feed-forward only (``kp = ki = 0``), so a step test of the set point is a step of
  the duty.
- **Position loops** (velocity command → x, y; spin command → θ): an integrator behind a
  first-order lag and dead time, ``G(s) = K·e^(−θs)/(s(τs + 1))`` (the wheel loops and
  the set-point shaping are the lag). Identified from a small closed-loop step with the
  gains in force, fitting the recorded PID output to the measured pose.

Both fits build the model with python-control (``control.tf`` with a Padé approximation
of the delay), discretise it for an input held over each 20 ms period (``control.c2d``,
zero-order hold, as the firmware holds its output), run it on the recorded input and fit
``(K, τ, θ)`` by least squares (``scipy.optimize.least_squares``). The rules then see the
delay a digital loop adds, half a sample period (Skogestad 2003): θ + T/2.

Rules, all PI (τc: the desired closed-loop time constant; SIMC's "tight" choice is τc = θₑ):

| plant | rule | effective delay θₑ | kp | ki |
| --- | --- | --- | --- | --- |
| FOPDT | SIMC (Skogestad 2003) | θ + T/2 | τ/(K(τc+θₑ)) | kp/min(τ, 4(τc+θₑ)) |
| FOPDT | Ziegler–Nichols (reaction curve, 1942) | θ + T/2 | 0.9τ/(Kθₑ) | kp/(3.33θₑ) |
| integrating | SIMC, half rule | θ + τ/2 + T/2 | 1/(K(τc+θₑ)) | kp/(4(τc+θₑ)) |
| integrating | Ziegler–Nichols, lag as delay | θ + τ + T/2 | 0.9/(Kθₑ) | kp/(3.33θₑ) |

T/2 is the delay a digital loop adds by holding its output for a sample period T = 20 ms
(Skogestad 2003). On the integrating plants the lag is folded into the delay (SIMC's half
rule): a short closed-loop step cannot tell a lag from a delay, but it does measure their
sum, so rules that use only the sum stay sane whatever the split. No derivative: the
firmware's wheel loops have none, and on the position loops SIMC keeps D only for lags
longer than the delay. The wheel loops keep the firmware's feed-forward structure: kff = 1/K,
the identified plant's inverse, carries the set point and the PI trims. Output and
integrator limits stay the firmware defaults'.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from controllers.config import LOOP_NAMES, WHEEL_LOOPS, Gains
from controllers.pid import PidGains

if TYPE_CHECKING:  # the tuning session imports the simulator's client
    from teamserver.tuning_session import LinkTuningSession

RULES = ("simc", "zn")
PADE_ORDER = 3  # Padé approximation of the dead time; 3rd order is exact to < 1 % here
# s; the shortest delay a fit may find. A step test's sample carries the measurement of the
# period before its stamp (the wheel speed averaged over the 20 ms up to tick 0, 10 ms
# before the output it is stamped with; the pose from tick 1-3 for the output at tick 4:
# firmware.md's task table), so the samples show the loop's own sampling as about one
# period of delay, and no plant answers sooner. Without the bound, the motor-side encoder's
# quick first turn through the gearbox backlash fits as a 5 ms delay, and SIMC's gains on
# that model drive the real wheel loop into a limit cycle.
MIN_DEAD_TIME = 0.02
SIMULATION_SUBSTEPS = 10  # fine steps per 20 ms sample when simulating a model

# Identification experiments (ours): small enough to stay near-linear, large enough to
# stand well above the encoder's 7.6 mm/s quantum and vision noise.
WHEEL_BUMP_AMPLITUDE = 0.8  # m/s set point
WHEEL_BUMP_FEED_FORWARD = 0.5  # duty per m/s: a 0.4 duty bump, well inside saturation
WHEEL_BUMP_DURATION = 0.6  # s; several wheel time constants (50–100 ms)
POSITION_STEP = {"x": 0.3, "y": 0.3, "th": 0.6}  # m, m, rad
POSITION_STEP_DURATION = 1.5  # s


def _control():
    try:
        import control
    except ImportError as error:  # pragma: no cover - the extra is missing
        raise ImportError("classical tuning needs python-control: "
                          "pip install -e '.[tune]'") from error
    return control


@dataclass(frozen=True)
class PlantModel:
    """K·e^(−θs)/(τs + 1), times 1/s when ``integrating``."""

    gain: float  # K: output unit per input unit (per s when integrating)
    time_constant: float  # τ, s
    dead_time: float  # θ, s
    integrating: bool = False

    def transfer_function(self, pade_order: int = PADE_ORDER):
        """The model as a python-control transfer function (delay by Padé)."""
        control = _control()
        den = [self.time_constant, 1.0, 0.0] if self.integrating else [self.time_constant, 1.0]
        plant = control.tf([self.gain], den)
        if self.dead_time > 0.0:
            plant = plant * control.tf(*control.pade(self.dead_time, pade_order))
        return plant

    def simulate(self, t: Sequence[float], u: Sequence[float],
                 substeps: int = SIMULATION_SUBSTEPS) -> np.ndarray:
        """The model's response at times ``t`` (evenly spaced, from rest) to the input
        ``u[k]`` held from ``t[k]`` to ``t[k+1]``, as a digital controller holds its output.

        The continuous model is discretised exactly for a held input (``control.c2d``,
        zero-order hold) on a grid ``substeps`` times finer than the samples, then run.
        """
        from scipy.signal import lfilter

        control = _control()
        t = np.asarray(t, dtype=float)
        dt = float(t[1] - t[0]) / substeps
        discrete = control.c2d(self.transfer_function(), dt, method="zoh")
        num = np.atleast_1d(np.squeeze(discrete.num[0][0]))
        den = np.atleast_1d(np.squeeze(discrete.den[0][0]))
        fine = lfilter(num, den, np.repeat(np.asarray(u, dtype=float), substeps))
        return fine[::substeps]


def fit_plant(t: Sequence[float], u: Sequence[float], y: Sequence[float],
              integrating: bool = False) -> PlantModel:
    """Least-squares fit of the model's response to the recorded input ``u`` onto the
    measured ``y`` (both relative to their values at rest before the step)."""
    from scipy.optimize import least_squares

    t = np.asarray(t, dtype=float) - t[0]
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(t) < 5:
        raise ValueError("fit_plant needs at least five samples")
    span = float(t[-1])
    scale = max(float(np.max(np.abs(y))), 1e-9)

    def residual(p):
        model = PlantModel(p[0], p[1], p[2], integrating)
        return (model.simulate(t, u) - y) / scale

    if integrating:
        slope = (y[-1] - y[len(y) // 2]) / max(t[-1] - t[len(y) // 2], 1e-3)
        mean_u = float(np.mean(u[len(u) // 2:]))
        k0 = abs(slope / mean_u) if abs(mean_u) > 1e-6 else 1.0
        k0 = k0 if k0 > 1e-3 else 1.0
        guess = (k0, 0.1, 0.03)
    else:
        k0 = float(np.mean(y[-max(3, len(y) // 5):])) / float(np.mean(u[-max(3, len(u) // 5):]))
        guess = (max(k0, 1e-3), 0.05, 0.02)
    guess = (guess[0], guess[1], max(guess[2], MIN_DEAD_TIME))
    fit = least_squares(residual, guess, bounds=([1e-4, 1e-3, MIN_DEAD_TIME],
                                                 [1e3, span, span / 2]),
                        x_scale=[guess[0], 0.05, 0.02])
    k, tau, theta = (float(v) for v in fit.x)
    return PlantModel(k, tau, theta, integrating)


def pid_for(plant: PlantModel, rule: str, base: PidGains,
            closed_loop_time: float | None = None, sample_period: float = 0.02) -> PidGains:
    """PI gains for ``plant`` by ``rule`` ("simc" or "zn"), other fields from ``base``, for
    a loop sampled every ``sample_period`` s. ``closed_loop_time`` is SIMC's τc (default:
    the effective delay, its "tight" choice)."""
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    k, tau, hold = plant.gain, plant.time_constant, sample_period / 2.0
    if plant.integrating:
        theta = plant.dead_time + (tau / 2.0 if rule == "simc" else tau) + hold
        tc = theta if closed_loop_time is None else closed_loop_time
        if rule == "simc":
            kp = 1.0 / (k * (tc + theta))
            ki = kp / (4.0 * (tc + theta))
        else:
            kp = 0.9 / (k * theta)
            ki = kp / (3.33 * theta)
        return dataclasses.replace(base, kp=kp, ki=ki, kd=0.0)
    theta = plant.dead_time + hold
    tc = theta if closed_loop_time is None else closed_loop_time
    if rule == "simc":
        kp = tau / (k * (tc + theta))
        ki = kp / min(tau, 4.0 * (tc + theta))
    else:
        kp = 0.9 * tau / (k * theta)
        ki = kp / (3.33 * theta)
    return dataclasses.replace(base, kp=kp, ki=ki, kd=0.0, kff=1.0 / k)


def closed_loop_poles(plant: PlantModel, gains: PidGains) -> np.ndarray:
    """Poles of the linear loop: the PID (parallel form, filtered derivative) on the plant
    (Padé delay). Negative real parts: the loop is stable."""
    control = _control()
    s = control.tf("s")
    pid = gains.kp + gains.ki / s
    if gains.kd:
        pid = pid + gains.kd * s / (max(gains.tf, 1e-3) * s + 1.0)
    return np.asarray(control.poles(control.feedback(pid * plant.transfer_function(), 1)))


# --- identification over the link ----------------------------------------------------


@dataclass(frozen=True)
class Identification:
    """Each loop's fitted plant, and the experiment it came from."""

    plants: dict[str, PlantModel]


def identify_wheels(session: LinkTuningSession, loops: Sequence[str] = WHEEL_LOOPS,
                    rest_ms: int = 400) -> dict[str, PlantModel]:
    """Open-loop bump tests of the wheel loops over the link: feed-forward-only gains, a
    step of the set point (so of the duty), the loop's gains put back afterwards."""
    plants = {}
    for loop in loops:
        before = session.read_gains(loop)
        session.set_gains(loop, dataclasses.replace(before, kp=0.0, ki=0.0, kd=0.0,
                                                    kff=WHEEL_BUMP_FEED_FORWARD))
        response = session.step_test(loop, WHEEL_BUMP_AMPLITUDE, WHEEL_BUMP_DURATION)
        session.set_gains(loop, before)
        session.hold(rest_ms)
        t, _, speed, duty = response.columns()
        plants[loop] = fit_plant(t, duty, speed)
    return plants


def identify_position(session: LinkTuningSession, loops: Sequence[str] = ("x", "y", "th"),
                      rest_ms: int = 1000) -> dict[str, PlantModel]:
    """Small closed-loop steps of the position loops with the gains in force, and back."""
    plants = {}
    for loop in loops:
        for sign in (1.0, -1.0):  # there and back, so the robot ends where it started
            response = session.step_test(loop, sign * POSITION_STEP[loop],
                                         POSITION_STEP_DURATION)
            session.hold(rest_ms)
            if sign > 0:
                t, _, y, u = response.columns()
                plants[loop] = fit_plant(t, u, np.asarray(y) - y[0], integrating=True)
    return plants


def classical_gains(session: LinkTuningSession, rule: str, loops: Sequence[str] = LOOP_NAMES,
                    base: Gains | None = None) -> tuple[dict[str, PidGains], Identification]:
    """Identify and tune ``loops`` on the robot behind ``session``, inner loops first: the
    wheels' bump tests, their new gains sent to the robot, then the position loops'
    steps with those in force (their plant holds the wheel loops). The robot is left
    running the new gains."""
    base = base if base is not None else Gains()
    gains: dict[str, PidGains] = {}
    plants: dict[str, PlantModel] = {}
    wheels = [loop for loop in loops if loop in WHEEL_LOOPS]
    outer = [loop for loop in loops if loop not in WHEEL_LOOPS]
    if wheels:
        plants.update(identify_wheels(session, wheels))
        for loop in wheels:
            gains[loop] = pid_for(plants[loop], rule, base.of(loop))
            session.set_gains(loop, gains[loop])
        session.hold(500)
    if outer:
        plants.update(identify_position(session, outer))
        for loop in outer:
            gains[loop] = pid_for(plants[loop], rule, base.of(loop))
            session.set_gains(loop, gains[loop])
    return gains, Identification(plants)


def is_stable(plant: PlantModel, gains: PidGains) -> bool:
    poles = closed_loop_poles(plant, gains)
    return bool(np.all(poles.real < 0.0)) and all(math.isfinite(p) for p in poles.real)
