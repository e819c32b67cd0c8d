"""How the defaults were calibrated to the paper's Section 4: the knobs, the objective, the
search (``ubot_cli/calibrate_paper.py``; needs the ``tune`` extra for Optuna).

Every physical part number and every firmware rule is chosen on its own grounds
(docs/calibration.md). What remains unknown is searched here, against the two-sided bands
of ``ubot_env.section4``, and the rows it was searched against are marked "input" in the
table; the others are the model's results:

* ``xy_kp``: the position loops' gain (the paper's gains are not published); sets the
  0.5 m time.
* ``max_acceleration``: the firmware's set-point shaping, its designers' choice below what
  the drive can do (the envelope, ``ubot_env.envelope``, is untouched by it).
* ``heading_kp``: the heading loop's gain.
* ``tolerance_scale``: one factor on the odometry-relevant manufacturing tolerances (wheel
  radius, wheel position, axle angle); sets the dead-reckoning drift.
* ``lab_heading_noise_deg`` (explored, then set on other grounds, so not a knob any more):
  the orientation noise of the paper's lab vision; the default is the ratio of
  orientation to position noise of ER-Force's calibrated model applied to the lab's 2 mm.
* ``wheel_ki``: the wheel loops' integral gain (how hard they hold a wheel's speed against
  friction and the yaw the robot's asymmetries put on it).
* ``com_offset_mm``: the scatter of the centre of mass across robots (battery, kicker).

The objective is the sum, over protocol seeds, of how far each checked row lies outside
its band, relative to the band's width, plus a small pull toward the band's middle so the
result is not on an edge.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from controllers import FirmwareConfig
from ubot_env.manufacturing import ManufacturingTolerances
from ubot_env.params import RobotParams
from ubot_env.section4 import run_columns
from ubot_env.section4_bands import check_bands
from ubot_env.vision import VISION_PROFILES, VisionProfile

# The tolerances the scale multiplies; the motors' and the centre of mass's stay as set.
ODOMETRY_TOLERANCES = ("wheel_radius", "mount_radius", "mount_angle", "axle_angle")


@dataclass(frozen=True)
class Knob:
    name: str
    low: float
    high: float
    log: bool = False


KNOBS = (
    Knob("xy_kp", 1.4, 4.0),
    Knob("max_acceleration", 0.5, 1.6),
    Knob("heading_kp", 1.0, 8.0),
    Knob("tolerance_scale", 0.05, 2.0, log=True),
    Knob("wheel_ki", 3.0, 15.0, log=True),
    Knob("com_offset_mm", 2.0, 8.0),
)


def apply(values: Mapping[str, float], robot: RobotParams | None = None,
          firmware: FirmwareConfig | None = None) -> tuple[RobotParams, FirmwareConfig]:
    """The robot design and firmware with the knobs' values set."""
    robot = robot if robot is not None else RobotParams()
    fw = firmware if firmware is not None else FirmwareConfig()
    if "xy_kp" in values:
        fw = fw.with_gains(x=dataclasses.replace(fw.gains.x, kp=values["xy_kp"]),
                           y=dataclasses.replace(fw.gains.y, kp=values["xy_kp"]))
    if "heading_kp" in values:
        fw = fw.with_gains(th=dataclasses.replace(fw.gains.th, kp=values["heading_kp"]))
    if "max_acceleration" in values:
        fw = dataclasses.replace(fw, limits=dataclasses.replace(
            fw.limits, max_acceleration=values["max_acceleration"]))
    if "wheel_ki" in values:
        fw = fw.with_gains(**{w: dataclasses.replace(fw.gains.of(w), ki=values["wheel_ki"])
                              for w in ("w1", "w2", "w3")})
    if "com_offset_mm" in values:
        robot = dataclasses.replace(robot, tolerances=dataclasses.replace(
            robot.tolerances, com_offset=values["com_offset_mm"] / 1000.0))
    if "tolerance_scale" in values:
        t = robot.tolerances
        scale = values["tolerance_scale"]
        robot = dataclasses.replace(robot, tolerances=dataclasses.replace(
            t, **{n: getattr(t, n) * scale for n in ODOMETRY_TOLERANCES}))
    return robot, fw


def band_loss(checks) -> tuple[float, dict[str, float]]:
    """How far outside their bands the checks are (0 inside), relative to each band's
    width, plus 0.05 per unit of distance from the middle (inside or out)."""
    total, misses = 0.0, {}
    for c in checks:
        low, high = c.band.low, c.band.high
        width = (high - low) if math.isfinite(high) else max(abs(low), 1.0)
        if math.isnan(c.value):
            miss = 1.0
        elif c.value < low:
            miss = (low - c.value) / width
        elif c.value > high:
            miss = (c.value - high) / width
        else:
            miss = 0.0
        centre = 0.0
        if math.isfinite(high) and not math.isnan(c.value):
            centre = abs(c.value - 0.5 * (low + high)) / width
        total += miss + 0.05 * centre
        if miss:
            misses[f"{c.band.key}({c.profile})"] = round(c.value, 4)
    return total, misses


def lab_profile(values: Mapping[str, float]) -> VisionProfile:
    """The lab vision profile with the knob's orientation noise (default: as shipped)."""
    lab = VISION_PROFILES["lab"]
    if "lab_heading_noise_deg" not in values:
        return lab
    return dataclasses.replace(lab, heading_noise=math.radians(values["lab_heading_noise_deg"]))


def evaluate(values: Mapping[str, float], seeds: Sequence[int] = (0, 1),
             tries: int = 20) -> tuple[float, dict]:
    """The objective for ``values``: band loss summed over protocol ``seeds``."""
    robot, fw = apply(values)
    columns = (lab_profile(values), "ssl", "off")
    total, details = 0.0, {}
    for seed in seeds:
        reports = run_columns(columns, tries=tries, seed=seed, robot=robot, firmware=fw)
        loss, misses = band_loss(check_bands(reports))
        total += loss
        details[str(seed)] = misses
    return total, details


def default_values() -> dict[str, float]:
    """The knobs' values in the shipped defaults."""
    robot, fw = RobotParams(), FirmwareConfig()
    base = ManufacturingTolerances()
    return {"xy_kp": fw.gains.x.kp, "max_acceleration": fw.limits.max_acceleration,
            "heading_kp": fw.gains.th.kp,
            "tolerance_scale": robot.tolerances.wheel_radius / base.wheel_radius,
            "wheel_ki": fw.gains.w1.ki, "com_offset_mm": 1000.0 * robot.tolerances.com_offset}
