"""The flat kicker as physics: source energy → solenoid current → force on the plunger → ball speed.

The paper (Sec. 3) gives a solenoid "with a 25 mm travel pusher" whose driver controls "the
actuation power applied to the solenoid"; Sec. 4 measures 2.8 m/s with the enhanced driver and
1.4 m/s with the 2015 one. Here the speed is a result, not an input: one solenoid parameter
(``inductance_in``) is calibrated so that the enhanced driver's level 9 gives 2.8 m/s, and the
2015 driver's speed and every level's speed follow from the model and each driver's hardware.

Model (x: plunger travel 0..stroke, v = dx/dt, i: coil current, q: charge drawn from the source)
  L(x) = L_out + g·x,  g = dL/dx = (L_in − L_out)/stroke        (linear-inductance solenoid)
  switch on:  L·di/dt = V_s − i·(R_coil + R_switch + R_source) − i·g·v,  dq/dt = i
              capacitor: V_s = V_charge − q/C, R_source = ESR;  battery: V_s = EMF, R_source = r_int
  switch off: L·di/dt = −i·R_coil − V_diode − i·g·v  (flyback diode; i never reverses)
  force:      F = ½·i²·g (co-energy), on plunger + plate + ball:  (m_p + m_b)·a = F − k·x − F_f
Level n of ``levels`` switches the coil on for t_pulse = n/levels · max_pulse (0: no kick). A
drained capacitor (V_c ≤ 0) stops feeding the coil and the current freewheels through the diode
(it clamps the electrolytic at ≈ 0 V). Fixed-step RK4 (100 µs, 0.1 of the smallest L/R; speeds
agree with 5 µs steps to 1e-4 m/s), a step ending exactly at the pulse end, the stroke end
interpolated within its step.

Ball release (push kick, the ball resting on the plate): the plate can only push, so the contact
force m_b·a goes negative — the ball leaves — the moment the joint acceleration turns negative.
The ball therefore leaves at the peak joint speed, or at the stroke end if the plunger still
accelerates there (it then stops on its end stop). After a release the plunger moves alone
(mass m_p) until the pulse ends (it still draws energy). It does not catch the ball again: a
release means spring and friction outgrew the magnetic force, and alone the plunger decelerates
harder still (a sweep over 30-100 V, 0-1000 N/m, L_in 30-200 mH, 14-60 ms pulses found no
re-contact), so none is modelled. Floor drag on the ball during the ~10 ms push is neglected.

Drivers (``KICKER_DRIVERS``; same solenoid, different electronics; hardware values ours):
  enhanced  boost charger (5 W, 85 %) → 4700 µF / 35 V electrolytic at 30 V (2.1 J) → MOSFET
  2015      the solenoid switched straight off the robot's 3S LiPo (the World passes its
            robot's BatteryParams: a charged pack, 12.3 V behind 0.10 Ω) through a
            TIP120-class Darlington, whose saturation voltage (1.5 V) a MOSFET does not have
Each max_pulse is about the full-power stroke time on that driver (longer only heats the coil).

What it predicts (SolenoidParams() defaults, 46 g ball, the charged pack; ``speed_table``), m/s:
  level      1     2     3     4     5     6     7     8     9
  enhanced  0.72  1.47  1.93  2.23  2.45  2.61  2.72  2.79  2.80   (calibrated at level 9)
  2015      0.27  0.58  0.81  0.99  1.12  1.23  1.31  1.36  1.39   (paper: 1.4; not fitted)
The 2015 driver's 1.39 m/s comes from its own hardware: about 3 A (the pack's 12.3 V less the
Darlington's 1.5 V, over 3.2 Ω, less the back-EMF) leaves a few newtons of net push over the
stroke, against ≈ 13.5 N from the bank: a quarter of the work, half the speed. It hardly
depends on L_in (the pack's current sets it), but it does on the bank voltage chosen for the
enhanced driver, through the calibration: 32 V would give L_in 39.6 mH and a slower 2015
kick, 35 V slower still; below 29 V no L_in reaches 2.8 m/s in 14 ms. It scales with the
pack: a flatter pack, a slower kick.
Both curves rise strictly and saturate: the first two steps are alike (in the shortest pulses
the current is still rising), then each step is smaller than the last (the plunger is near
its end stop by then, and the coil's stored current finishes the push either way).
Level 9, enhanced: 1.34 J drawn (the bank falls from 30 to 18 V), 6.7 A peak at 1.6 ms, 13 % of
it in ball energy (6-15 % over the levels); 2015: 0.77 J from the pack, 3.0 A peak, 6 %.
Coil resistance takes most of the rest. Recharge from empty: 0.50 s (½CV²/(P·η), enhanced);
the 2015 driver fires again after ``min_refire`` (0.1 s).
A 10-level table takes 6 ms (enhanced) or 12 ms (2015) on one core; ``speed_table`` caches.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from dataclasses import field as dc_field

import numpy as np

from controllers.param_checks import (
    ParameterError,
    require,
    require_non_negative,
    require_positive,
    require_range,
)

SUPPLIES = ("capacitor", "battery")
# The robot's pack, when a caller gives none: ubot_env.params.BatteryParams's defaults (a
# test checks they agree; the World always passes its robot's own).
PACK_VOLTAGE = 12.3  # V, open circuit
PACK_RESISTANCE = 0.10  # Ω
STEP = 100e-6  # s; RK4 step: ≤ 0.1 of the smallest electrical time constant L_out/R ≈ 0.9 ms
MAX_TIME = 0.2  # s; guard: every kick here is over in < 40 ms


@dataclass(frozen=True)
class SolenoidParams:
    """A push solenoid with a flat plate on its plunger (paper Sec. 3: 25 mm travel)."""

    stroke: float = 0.025  # m; paper Sec. 3, "a solenoid with a 25 mm travel pusher"
    coil_resistance: float = 3.0  # Ω; ours: 12 V intermittent-duty frame solenoid, ≈ 4 A at 12 V
    inductance_out: float = 0.003  # H; ours: plunger out, large air gap (a few mH is typical)
    # calibrated: enhanced driver, level 9 → 2.8 m/s (paper Sec. 4); calibrate_solenoid() gives it
    inductance_in: float = 0.0565  # H; plunger in, rounded to 0.1 mH (≈ 19 × L_out)
    plunger_mass: float = 0.040  # kg; ours: ≈ 30 g steel plunger + 10 g plate
    spring_stiffness: float = 100.0  # N/m; ours: light return spring, 2.5 N at full stroke
    friction_force: float = 0.3  # N; ours: plunger sliding in its tube and the plate's guides
    diode_drop: float = 0.8  # V; ours: fast flyback diode (UF400x class) at a few amps

    def __post_init__(self) -> None:
        require_positive(self, "stroke", "coil_resistance", "inductance_out", "inductance_in",
                         "plunger_mass")
        require_non_negative(self, "spring_stiffness", "friction_force", "diode_drop")
        require(self, "inductance_in", self.inductance_in > self.inductance_out,
                "must exceed inductance_out (the plunger is pulled into the coil)")

    @property
    def inductance_gradient(self) -> float:
        """dL/dx, H/m: the plunger's force is ½·i²·dL/dx."""
        return (self.inductance_in - self.inductance_out) / self.stroke


@dataclass(frozen=True)
class KickerDriver:
    """The electronics between the robot's battery and the coil."""

    name: str
    supply: str  # "capacitor" (charged bank) or "battery" (switched straight off the pack)
    max_pulse: float  # s; coil on-time at the top level
    switch_resistance: float = 0.02  # Ω; logic-level MOSFET on-resistance (IRLZ44N class)
    switch_drop: float = 0.0  # V; a bipolar switch's saturation voltage (0 for a MOSFET)
    min_refire: float = 0.1  # s; ours: firmware's shortest kick-to-kick time (ER-Force: 0.1 s)
    capacitance: float = 0.0  # F; capacitor supply only
    charge_voltage: float = 0.0  # V; capacitor supply only
    capacitor_rating: float = 0.0  # V; capacitor supply only: charge_voltage must not exceed it
    capacitor_esr: float = 0.0  # Ω; capacitor supply only
    charger_power: float = 0.0  # W; boost charger output power, capacitor supply only
    charger_efficiency: float = 1.0  # 1; boost charger efficiency, capacitor supply only

    def __post_init__(self) -> None:
        require(self, "name", isinstance(self.name, str) and bool(self.name),
                "must be a non-empty string")
        require(self, "supply", self.supply in SUPPLIES, f"must be one of {SUPPLIES}")
        require_positive(self, "max_pulse")
        require_non_negative(self, "switch_resistance", "switch_drop", "min_refire",
                             "capacitance",
                             "charge_voltage", "capacitor_rating", "capacitor_esr",
                             "charger_power")
        require_range(self, "charger_efficiency", 0.0, 1.0)
        if self.supply == "capacitor":
            require_positive(self, "capacitance", "charge_voltage", "charger_power",
                             "charger_efficiency")
            require(self, "charge_voltage", self.charge_voltage <= self.capacitor_rating,
                    f"must not exceed capacitor_rating ({self.capacitor_rating} V)")

    @property
    def stored_energy(self) -> float:
        """Energy in the charged bank, J (0 for a battery driver)."""
        return 0.5 * self.capacitance * self.charge_voltage**2

    @property
    def recharge_time(self) -> float:
        """Time to charge the bank from empty, s: ½CV²/(P·η); 0 for a battery driver."""
        if self.supply == "battery":
            return 0.0
        return self.stored_energy / (self.charger_power * self.charger_efficiency)

    @property
    def refire_interval(self) -> float:
        """Shortest time between kicks, s: the recharge, but never under ``min_refire``."""
        return max(self.recharge_time, self.min_refire)


KICKER_DRIVERS: dict[str, KickerDriver] = {
    "enhanced": KickerDriver(
        name="enhanced", supply="capacitor",
        max_pulse=0.014,  # s; ours: ≈ the 13.5 ms full-power stroke on this bank
        capacitance=4700e-6,  # F; ours: one 4700 µF / 35 V electrolytic, hobby part
        charge_voltage=30.0,  # V; ours: 86 % of the rating, the usual derating margin
        capacitor_rating=35.0,  # V; that part's rating
        capacitor_esr=0.05,  # Ω; ours: typical for that part at 100 Hz
        charger_power=5.0,  # W; ours: small boost module off the 3S pack
        charger_efficiency=0.85,  # 1; ours: typical small boost converter
    ),
    "2015": KickerDriver(
        name="2015", supply="battery",
        max_pulse=0.028,  # s; ours: ≈ the 27.4 ms full-power stroke off the battery
        # A first driver's usual switch: a TIP120-class Darlington, whose saturation voltage
        # (datasheet: at most 2 V at 3 A; ours 1.5 V) a MOSFET does not have.
        switch_drop=1.5,
        switch_resistance=0.05,  # Ω; ours: its leads and the wiring to the coil
    ),
}


@dataclass(frozen=True)
class KickTrace:
    """One kick's samples, for plotting: s, A, m, m/s, V (capacitor; the EMF for a battery)."""

    t: np.ndarray
    current: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    source_voltage: np.ndarray


@dataclass(frozen=True)
class KickResult:
    """What one kick did."""

    ball_speed: float  # m/s; the ball's speed as it leaves the plate
    pulse: float  # s; coil on-time
    peak_current: float  # A
    energy_in: float  # J; drawn from the source (capacitor ½C(V0² − V²), or battery EMF·charge)
    ball_energy: float  # J; ½·m_ball·ball_speed²
    time_to_stroke: float | None  # s; the plunger (pushing the ball) reached its end stop; None
    #                               when the ball left mid-stroke or there was no kick
    trace: KickTrace | None = dc_field(default=None, compare=False, repr=False)

    @property
    def efficiency(self) -> float:
        """Ball kinetic energy over energy drawn from the source, 1 (0 for no kick)."""
        return self.ball_energy / self.energy_in if self.energy_in > 0 else 0.0


def _check_args(level: int, levels: int, ball_mass: float, battery_voltage: float,
                battery_resistance: float) -> None:
    def fail(name: str, value: object, why: str) -> None:
        raise ParameterError(f"simulate_kick {name} {why} (got {value!r})")

    def is_int(value: object) -> bool:
        return isinstance(value, int) and not isinstance(value, bool)

    if not is_int(levels) or levels < 1:
        fail("levels", levels, "must be an integer >= 1")
    if not is_int(level) or not 0 <= level <= levels:
        fail("level", level, f"must be an integer in [0, {levels}]")
    for name, value, zero_ok in (("ball_mass", ball_mass, False),
                                 ("battery_voltage", battery_voltage, False),
                                 ("battery_resistance", battery_resistance, True)):
        finite = isinstance(value, int | float) and math.isfinite(value)
        if not finite or value < 0 or (value == 0 and not zero_ok):
            fail(name, value, "must be a finite number " + (">= 0" if zero_ok else "> 0"))


def simulate_kick(solenoid: SolenoidParams, driver: KickerDriver, level: int, levels: int = 9,
                  ball_mass: float = 0.046, battery_voltage: float = PACK_VOLTAGE,
                  battery_resistance: float = PACK_RESISTANCE, trace: bool = False) -> KickResult:
    """One push kick at ``level`` (0..levels); battery_* are the robot's pack (BatteryParams)."""
    _check_args(level, levels, ball_mass, battery_voltage, battery_resistance)
    pulse = driver.max_pulse * level / levels
    if level == 0:
        return KickResult(0.0, 0.0, 0.0, 0.0, 0.0, None)
    s = solenoid
    g, l_out, m_p = s.inductance_gradient, s.inductance_out, s.plunger_mass
    k, f_f = s.spring_stiffness, s.friction_force
    cap = driver.supply == "capacitor"
    v0 = driver.charge_voltage if cap else battery_voltage
    v_switch = driver.switch_drop
    c = driver.capacitance if cap else math.inf
    r_on = s.coil_resistance + driver.switch_resistance + (
        driver.capacitor_esr if cap else battery_resistance)
    r_off, v_d = s.coil_resistance, s.diode_drop

    on = True  # switch closed and the source able to drive the coil
    mass, push = m_p + ball_mass, 0.0  # push: +1 moving forward, −1 back, 0 at rest this step

    def deriv(i: float, x: float, v: float, q: float) -> tuple[float, float, float, float]:
        emf = i * g * v
        if on:
            di, dq = (max(v0 - q / c - v_switch, 0.0) - i * r_on - emf) / (l_out + g * x), i
        else:
            di, dq = ((-i * r_off - v_d - emf) / (l_out + g * x) if i > 0 else 0.0), 0.0
        a = (0.5 * i * i * g - k * x - f_f * push) / mass if push else 0.0
        return di, v, a, dq

    t = i = x = v = q = 0.0
    peak, ball_speed, t_stroke = 0.0, 0.0, None
    attached, released, at_stop = True, False, False
    rows: list[tuple[float, ...]] = [(0.0, 0.0, 0.0, 0.0, v0)] if trace else []
    while t < MAX_TIME:
        if on and t >= pulse - 1e-12:
            on = False
        h = min(STEP, pulse - t) if on else STEP
        if at_stop:
            push = 0.0
        elif v != 0.0:
            push = math.copysign(1.0, v)
        else:  # at rest: static friction holds unless the net force beats it
            net = 0.5 * i * i * g - k * x
            push = math.copysign(1.0, net) if abs(net) > f_f else 0.0
        d1 = deriv(i, x, v, q)
        d2 = deriv(i + h / 2 * d1[0], x + h / 2 * d1[1], v + h / 2 * d1[2], q + h / 2 * d1[3])
        d3 = deriv(i + h / 2 * d2[0], x + h / 2 * d2[1], v + h / 2 * d2[2], q + h / 2 * d2[3])
        d4 = deriv(i + h * d3[0], x + h * d3[1], v + h * d3[2], q + h * d3[3])
        ni = max(0.0, i + h / 6 * (d1[0] + 2 * d2[0] + 2 * d3[0] + d4[0]))  # diode: no reversal
        nx = x + h / 6 * (d1[1] + 2 * d2[1] + 2 * d3[1] + d4[1])
        nv = v + h / 6 * (d1[2] + 2 * d2[2] + 2 * d3[2] + d4[2])
        nq = q + h / 6 * (d1[3] + 2 * d2[3] + 2 * d3[3] + d4[3])
        if cap and nq >= c * v0:  # bank drained: the flyback diode clamps it, the coil freewheels
            nq, on = c * v0, False
        if push and v * nv < 0.0:  # friction cannot reverse the motion within a step
            nv = 0.0
        t += h
        if attached and nx >= s.stroke:
            frac = (s.stroke - x) / (nx - x)
            ball_speed, t_stroke = v + frac * (nv - v), t - h + frac * h
            attached, released = False, True
        elif attached and nv < v:  # joint deceleration: the plate can only push, the ball leaves
            ball_speed, attached, released, mass = v, False, True, m_p
        if nx >= s.stroke:
            nx, nv, at_stop = s.stroke, 0.0, True
        elif nx <= 0.0 and nv < 0.0:
            nx, nv = 0.0, 0.0
        i, x, v, q = ni, nx, nv, nq
        peak = max(peak, i)
        if trace:
            rows.append((t, i, x, v, v0 - q / c if cap else v0))
        if not on and t >= pulse - 1e-12 and (released or (i == 0.0 and v == 0.0)):
            break
    energy = 0.5 * c * (v0**2 - (v0 - q / c) ** 2) if cap else v0 * q
    samples = None
    if trace:
        cols = np.array(rows).T
        samples = KickTrace(cols[0], cols[1], cols[2], cols[3], cols[4])
    return KickResult(ball_speed, pulse, peak, energy, 0.5 * ball_mass * ball_speed**2,
                      t_stroke, samples)


@functools.lru_cache(maxsize=64)
def speed_table(solenoid: SolenoidParams, driver: KickerDriver, levels: int = 9,
                ball_mass: float = 0.046, battery_voltage: float = PACK_VOLTAGE,
                battery_resistance: float = PACK_RESISTANCE) -> tuple[float, ...]:
    """Ball speed for each level 0..levels, m/s (pure, so cached by its frozen arguments)."""
    return tuple(simulate_kick(solenoid, driver, n, levels, ball_mass, battery_voltage,
                               battery_resistance).ball_speed for n in range(levels + 1))


def calibrate_solenoid(target_speed: float = 2.8,
                       driver: KickerDriver = KICKER_DRIVERS["enhanced"],
                       solenoid: SolenoidParams | None = None, levels: int = 9,
                       ball_mass: float = 0.046,
                       bracket: tuple[float, float] = (0.02, 0.08)) -> SolenoidParams:
    """``solenoid`` (default SolenoidParams()) with the ``inductance_in`` (H, searched in
    ``bracket``) that makes ``driver``'s top level kick at ``target_speed`` (paper Sec. 4).

    The speed rises with L_in, peaks near 90 mH (a slower coil, the same pulse) and falls
    again; the default bracket holds the root on the rising side, the smaller coil."""
    from scipy.optimize import brentq  # here: importing it costs ≈ 1 s, only calibration needs it

    base = solenoid if solenoid is not None else SolenoidParams()

    def miss(l_in: float) -> float:
        s = replace(base, inductance_in=l_in)
        return simulate_kick(s, driver, levels, levels, ball_mass).ball_speed - target_speed

    lo, hi = bracket
    if miss(lo) * miss(hi) > 0:
        raise ParameterError(f"calibrate_solenoid: {target_speed} m/s is not reachable with "
                             f"inductance_in in {bracket} H on the {driver.name!r} driver")
    return replace(base, inductance_in=brentq(miss, lo, hi, xtol=1e-7))
