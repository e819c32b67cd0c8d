"""Fit a U-bot's plant to its identification log: radii, latencies, then the drives.

Three fits, in order, each on what the log measured (``ubot_env.sysid.log``); the first two
live in ``ubot_env.sysid.fit_geometry``, the drives' here, and :func:`fit_record` runs all:

1. **Wheel radii** (:func:`fit_radii`): every excitation's displacement as vision saw it
   (the robot at rest before and after, averaged over a window of frames) against the
   displacement its encoder counts give with radii r₁, r₂, r₃ (paper Eq. 1, the design's
   wheel positions); the straight moves fix each radius, the spins their mean against the
   wheel base. Nonlinear least squares (``scipy.optimize.least_squares``).
2. **Latencies** (:func:`fit_latencies`): the link's one way from timed G→K round trips,
   less the firmware's turnaround (its task table); vision's as the frames' own stamp age
   plus whatever the stamps do not see, found by sliding the spins' heading as vision saw
   it against the heading the encoders give, in time.
3. **Drives** (:func:`fit_drives`): the model of ``ubot_env.sysid.drive_model`` run on every
   excitation's duties, its count increments per period against the encoders', by
   ``least_squares`` (trust-region reflective, bounded, parameters scaled by their
   nominal values) over each motor's back-EMF constant and resistance, the Coulomb
   friction, the body's inertia, the backlash, the actuation delay and the centre of mass,
   with the first excitation's backlash gaps and wheel angles as nuisance parameters.

Confidence intervals come from each fit's Jacobian at the optimum (for the drives, robust to
residuals correlated within an excitation), 95 % as ±1.96 σ, with the model's own error
(``MODEL_ERROR_RELATIVE``, ``MODEL_ERROR_ABSOLUTE``) added in quadrature: the noise alone
left intervals that covered the truth on hidden robots 3 to 7 times in 10, because the
model is simpler than the plant (docs/calibration.md compares them over hidden robots).

What the experiment cannot tell apart, and what is fitted instead (``NOT_IDENTIFIABLE``):
encoder counts show speed, never torque or current, so only ratios of torque to inertia
appear. With the gear efficiency η fixed (datasheet) and Kt = Ke (SI units, one motor
constant), the motor's torque per ampere follows from its back-EMF, which *is* measured;
with the bridge's current limit fixed (set by one resistor), the remaining scale between
resistance, inertia and friction is fixed too. The rest are sums: R_motor + R_on, the
drive's Coulomb friction + the wheel's rolling resistance, rotor + body inertia in a spin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from controllers.tuning_frames import wheel_signs
from ubot_env.params import RobotParams
from ubot_env.sysid import drive_model as dm
from ubot_env.sysid.experiment import ExperimentRecord
from ubot_env.sysid.fit_geometry import (  # noqa: F401 - fit's names for them too
    Z95,
    Estimate,
    FitError,
    _arrays,
    _clustered_covariance,
    fit_latencies,
    fit_radii,
)

# The drive fit's restarts: (parameter, factor on what the last descent found).
RESTARTS = ((dm.P_BACKLASH, 0.7), (dm.P_BACKLASH, 0.85), (dm.P_BACKLASH, 1.2),
            (dm.P_BACKLASH, 1.4))
MAX_EVALUATIONS = 60  # model runs of every excitation per drive fit (each ~0.1 s)
MAX_RESIDUAL_COUNTS = 6.0  # counts per period: a drive fit worse than this did not converge

# The model's own error, one standard deviation: what a fit misses on a robot beyond its
# noise, because the drive model is simpler than the plant it is fitted to (the intervals
# from the Jacobian see only the noise, and covered the truth 3 to 7 times in 10). Relative
# to the value, per family of parameters (absolute, in the parameter's unit, for the centre
# of mass and the actuation delay, whose truths lie near 0). Calibrated once on hidden
# robots 100-109 (``python -m ubot_cli.bench_sysid --first 100``): sqrt(RMS error² − mean
# fit sd²) per family; checked on robots 0-9, which it never saw (docs/calibration.md).
MODEL_ERROR_RELATIVE = {"back_emf": 0.0030, "resistance": 0.0088, "coulomb_friction": 0.0102,
                        "body_inertia": 0.0086, "backlash": 0.0064, "vision_latency": 0.030}
MODEL_ERROR_ABSOLUTE = {"com_x": 4.2e-4, "com_y": 4.2e-4,  # m
                        "actuation_delay": 7.1e-4}  # s


def with_model_error(name: str, estimate: Estimate) -> Estimate:
    """``estimate`` with its interval widened by the model's own error (``MODEL_ERROR_*``):
    the two standard deviations added in quadrature."""
    family = name.rstrip("0123456789").rstrip("_")
    if family in MODEL_ERROR_RELATIVE:
        model = MODEL_ERROR_RELATIVE[family] * abs(estimate.value)
    elif name in MODEL_ERROR_ABSOLUTE:
        model = MODEL_ERROR_ABSOLUTE[name]
    else:
        return estimate
    fit_sd = estimate.ci95 / Z95 if math.isfinite(estimate.ci95) else math.inf
    return Estimate(estimate.value, Z95 * math.hypot(fit_sd, model), estimate.unit)

NOT_IDENTIFIABLE = {
    "gear_efficiency": "torque never shows, only torque/inertia: η·Kt·N scales the drives' "
                       "torque, inertia and friction together. Fixed (datasheet); Kt = Ke.",
    "current_limit": "only current_limit·R, current_limit/J and R·J appear (two of three "
                     "independent): fixed at the bridge's design value.",
    "on_resistance": "in series with the armature: only R_motor + R_on is fitted; the "
                     "motor's share is the sum less the bridge's datasheet R_on.",
    "rolling_resistance": "a dry torque at the wheel like the gearbox's: fixed, and the "
                          "fitted Coulomb friction carries the rest.",
    "rotor_inertia": "enters a spin only as J_rotor·N² + J_wheel + I_body·r²/(3L²); the "
                     "brief backlash crossings cannot separate it: fixed (datasheet class), "
                     "the body's inertia is fitted.",
    "mass": "weigh the robot: the fit takes it as given (the straight moves see it only "
            "together with the drives' torque).",
    "viscous_friction": "at the speeds of these spins it is 2 % of the back-EMF's damping "
                        "and shows apart from it only in the current-limited run-ups: fits "
                        "started 30 % off end 40 % off with a lower residual, the Coulomb "
                        "friction and back-EMF constant a few % off to match. Fixed at the "
                        "design's (the free-run current's viscous share).",
    "stiction": "breakaway from rest takes under one 20 ms sample at these duties: fixed "
                "at its design ratio to the Coulomb friction.",
    "geometry": "each wheel's own mount radius, mount angle and axle angle: the design's "
                "(tolerances of a fraction of a mm and a tenth of a degree); their mean "
                "distance from the centre (wheel_base) and the centre of mass are fitted.",
}


@dataclass
class FitResult:
    """Everything the fits found."""

    estimates: dict[str, Estimate]
    params: np.ndarray  # the drive model's parameter vector (ubot_env.sysid.drive_model)
    residual_rms: float  # counts per period, drive fit
    radius_residual_rms: float  # m, radius fit
    link_latency: Estimate
    vision_latency: Estimate
    stamp_age: float  # s, median of arrival − capture stamp
    iterations: int
    gaps: np.ndarray = field(default_factory=lambda: np.zeros(0))  # nuisance
    traces: list[dict] = field(default_factory=list)  # per excitation, for plots


# --- 3. drives -------------------------------------------------------------------------
DRIVE_NAMES = ("back_emf_1", "back_emf_2", "back_emf_3", "resistance_1", "resistance_2",
               "resistance_3", "coulomb_friction", "body_inertia", "backlash",
               "actuation_delay", "com_x", "com_y")
DRIVE_UNITS = ("V·s/rad", "V·s/rad", "V·s/rad", "Ω", "Ω", "Ω", "N·m", "kg·m²", "rad", "s",
               "m", "m")
_DRIVE_INDEX = (dm.P_K, dm.P_K + 1, dm.P_K + 2, dm.P_R, dm.P_R + 1, dm.P_R + 2, dm.P_COULOMB,
                dm.P_INERTIA, dm.P_BACKLASH, dm.P_DELAY, dm.P_COM_X, dm.P_COM_Y)
# Parameters whose nominal is 0: their scale, and bounds (in that unit).
_ZERO_NOMINAL = {dm.P_DELAY: (0.005, -0.02, 0.05), dm.P_COM_X: (0.003, -0.03, 0.03),
                 dm.P_COM_Y: (0.003, -0.03, 0.03)}
ROW_PHASE_SCALE = math.pi / 5  # rad of wheel turn per unit of the starting-angle nuisance


@dataclass
class _Run:
    name: str
    duty: np.ndarray
    counts: np.ndarray
    signs: np.ndarray
    age: float
    period: float
    gap_wheels: tuple[int, ...]  # the wheels driven: each has a starting gap to fit


def _runs(record: ExperimentRecord) -> list[_Run]:
    out = []
    for rec in record.excitations:
        exc = record.plan.excitations[rec.index]
        duty, counts, age, period = _arrays(rec)
        signs = np.array(wheel_signs(exc.wheels), dtype=float)
        out.append(_Run(exc.name, duty, counts, signs, age, period,
                        tuple(k for k in range(3) if signs[k] != 0)))
    return out


def simulate_counts(setup: dm.ModelSetup, params: np.ndarray, run: _Run, gaps: np.ndarray,
                    wheels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The model's encoder counts at each read of ``run`` (from 0), shape (n, 3), and its
    backlash gaps then (rad); ``gaps`` and ``wheels``: where the gaps (fractions of half
    the band) and the wheels' angles (rad) start."""
    out = dm.simulate(setup, params, run.duty, run.signs, run.age, run.period, gaps, wheels)
    return out[:, :3] * setup.counts_per_rad, out[:, 3:6]


def fit_drives(record: ExperimentRecord, design: RobotParams, radii: np.ndarray,
               wheel_base: float, start: np.ndarray | None = None
               ) -> tuple[dict[str, Estimate], np.ndarray, float, int, np.ndarray, list[dict]]:
    """Returns (estimates, model parameters, RMS residual in counts per period, function
    evaluations, nuisance gaps, per-excitation traces)."""
    setup = dm.ModelSetup.for_design(design)
    base = dm.params_for(design) if start is None else start.copy()
    base[dm.P_RADIUS:dm.P_RADIUS + 3] = radii
    base[dm.P_BASE] = wheel_base
    runs = _runs(record)
    nominal = np.array([base[i] for i in _DRIVE_INDEX])
    scale = np.array([_ZERO_NOMINAL[i][0] if i in _ZERO_NOMINAL
                      else abs(dm.params_for(design)[i]) for i in _DRIVE_INDEX])
    n_phys = len(_DRIVE_INDEX)
    # Each backlash gap carries over from one excitation to the next (the position hold
    # between them barely moves the wheels), and so does each wheel's angle, which sets
    # where its roller rows are: only the first excitation's are unknown.
    n_nuisance = 6
    cpr = setup.counts_per_rad
    measured = [np.diff(run.counts, axis=0) for run in runs]
    mask = [np.repeat(run.signs[None, :] != 0, len(run.counts) - 1, axis=0) for run in runs]

    def unpack(x):
        p = base.copy()
        for i, idx in enumerate(_DRIVE_INDEX):
            p[idx] = x[i] * scale[i]
        return p, x[n_phys:n_phys + 6]

    def chain(p, first):
        """Every run's model counts and gaps, each starting where the last left its gaps
        and (by the measured counts) its wheels."""
        half = max(0.5 * p[dm.P_BACKLASH], 1e-12)
        start, wheels, out = first[:3], first[3:6] * ROW_PHASE_SCALE, []
        for run in runs:
            counts, gaps = simulate_counts(setup, p, run, start, wheels)
            out.append((counts, gaps))
            wheels = wheels + run.counts[-1] / cpr - (gaps[-1] - gaps[0])
            start = np.clip(gaps[-1] / half, -1.0, 1.0)
        return out

    def residual(x):
        p, first = unpack(x)
        out = []
        for (model, _), meas, m in zip(chain(p, first), measured, mask, strict=True):
            out.append((np.diff(model, axis=0) - meas)[m])
        return np.concatenate(out)

    x0 = np.concatenate([nominal / scale, np.zeros(n_nuisance)])
    lower = np.concatenate([np.array([_ZERO_NOMINAL[i][1] / _ZERO_NOMINAL[i][0]
                                      if i in _ZERO_NOMINAL else 0.2 for i in _DRIVE_INDEX]),
                            -np.ones(n_nuisance)])
    upper = np.concatenate([np.array([_ZERO_NOMINAL[i][2] / _ZERO_NOMINAL[i][0]
                                      if i in _ZERO_NOMINAL else 5.0 for i in _DRIVE_INDEX]),
                            np.ones(n_nuisance)])
    lower[DRIVE_NAMES.index("backlash")] = 0.0
    x0 = np.clip(x0, lower + 1e-9, upper - 1e-9)
    # Finite-difference steps: fine for the smooth parameters; the backlash and the
    # starting gaps act through the kernel's 2 ms engagement events, so their effect is
    # piecewise in a tiny step: a step of a few % of the band sees its real slope.
    steps = np.full(len(x0), 1e-2)
    steps[DRIVE_NAMES.index("backlash")] = 0.05
    steps[n_phys:n_phys + 3] = 0.05
    try:
        result = least_squares(residual, x0, bounds=(lower, upper), method="trf",
                               x_scale=1.0, diff_step=steps, max_nfev=MAX_EVALUATIONS,
                               ftol=1e-12, xtol=1e-12, gtol=1e-12)
    except (ValueError, np.linalg.LinAlgError) as error:
        raise FitError(f"the drive fit failed: {error}") from None
    rms = float(np.sqrt(np.mean(result.fun**2)))
    if result.status <= 0 or not np.isfinite(rms):
        raise FitError(f"the drive fit did not converge after {result.nfev} evaluations "
                       f"({result.message})")
    if rms > MAX_RESIDUAL_COUNTS:
        raise FitError(f"the drive fit did not converge: residual {rms:.1f} counts per "
                       f"period, over {MAX_RESIDUAL_COUNTS} (a log from a robot this model "
                       "does not describe, or a wrong design file?)")
    at_bound = [DRIVE_NAMES[i] for i in range(n_phys)
                if DRIVE_NAMES[i] != "backlash"
                and (result.x[i] <= lower[i] + 1e-6 or result.x[i] >= upper[i] - 1e-6)]
    if at_bound:
        raise FitError(f"the drive fit did not converge: {', '.join(at_bound)} ran into "
                       "its bound (the log does not look like this robot design)")
    sizes = [int(m.sum()) for m in mask]
    cov = _clustered_covariance(result.jac, result.fun, sizes)
    sd = np.sqrt(np.clip(np.diag(cov)[:n_phys], 0.0, None)) * scale
    p, gaps = unpack(result.x)
    estimates = {name: Estimate(float(p[idx]), float(Z95 * s), unit)
                 for name, idx, s, unit in zip(DRIVE_NAMES, _DRIVE_INDEX, sd, DRIVE_UNITS,
                                               strict=True)}
    traces = []
    for run, (model, model_gaps) in zip(runs, chain(p, gaps), strict=True):
        traces.append({"name": run.name, "period": run.period, "age": run.age,
                       "duty": run.duty, "signs": run.signs, "counts": run.counts,
                       "model": model, "gaps": model_gaps})
    return estimates, p, rms, int(result.nfev), gaps, traces


def fit_record(record: ExperimentRecord, design: RobotParams | None = None,
               start: np.ndarray | None = None,
               restarts: tuple[tuple[int, float], ...] = RESTARTS) -> FitResult:
    """All three fits on one run (``design``: the catalogue robot whose fixed values the fit
    takes; the default U-bot if None; ``restarts``: the drive fit's restarts, each a
    parameter and a factor on the value the best descent so far found)."""
    design = design if design is not None else RobotParams()
    if not record.excitations:
        raise FitError("the log holds no excitations")
    # The link first (the vision windows are placed with it), with nominal radii.
    nominal = np.array([g[3] for g in design.wheel_geometry()])
    link, _, _ = fit_latencies(record, design, nominal)
    _, geometry, _ = fit_radii(record, design, link.value * 1000)
    _, params, _, nfev0, _, traces = fit_drives(record, design, geometry[:3], geometry[3],
                                                start)
    # Again, with the backlash the drives showed taken out of the counts, then the drives
    # on the final radii.
    radius_estimates, geometry, radius_rms = fit_radii(record, design, link.value * 1000,
                                                       [t["gaps"] for t in traces])
    radii, wheel_base = geometry[:3], float(geometry[3])
    link, vision, stamp_age = fit_latencies(record, design, radii, wheel_base)
    best = fit_drives(record, design, radii, wheel_base, params)
    nfev = nfev0 + best[3]
    # The backlash acts through the kernel's 2 ms engagement events, so the cost is rough
    # along it and a descent can stop short: start again from the best so far with the
    # band 30 % and 15 % smaller and 20 % and 40 % larger, and keep the best. (Restarts
    # of the Coulomb friction ±15 % were tried too and found nothing better.)
    for column, factor in restarts:
        again = best[1].copy()
        again[column] *= factor
        try:
            other = fit_drives(record, design, radii, wheel_base, again)
        except FitError:
            continue
        nfev += other[3]
        if other[2] < best[2]:
            best = other
    estimates, params, rms, _, gaps, traces = best
    estimates.update(radius_estimates)
    estimates = {name: with_model_error(name, e) for name, e in estimates.items()}
    vision = with_model_error("vision_latency", vision)
    # The motor's own resistance: the fitted total less the bridge's datasheet R_on.
    for k in range(3):
        total = estimates[f"resistance_{k + 1}"]
        estimates[f"motor_resistance_{k + 1}"] = Estimate(
            total.value - design.driver.on_resistance, total.ci95, "Ω")
    estimates["link_latency"] = link
    estimates["vision_latency"] = vision
    return FitResult(estimates, params, rms, radius_rms, link, vision, stamp_age, nfev,
                     gaps, traces)


def calibrated_robot(result: FitResult, design: RobotParams | None = None) -> RobotParams:
    """``design`` with what the fit found: per wheel its motor's constant and resistance
    and its radius (as deviations, ``RobotParams.build``), the wheels' mean mount radius,
    the centre of mass, and the shared friction, backlash and body inertia. Built exactly
    (no manufacturing spread): this is one robot."""
    from dataclasses import replace

    from ubot_env.manufacturing import ManufacturingTolerances, RobotBuild, WheelBuild

    design = design if design is not None else RobotParams()
    e = result.estimates
    m = design.motor
    n = m.gear_ratio
    mount = e["wheel_base"].value - design.wheel_base
    wheels = tuple(WheelBuild(
        radius=e[f"wheel_radius_{k + 1}"].value - design.wheel.radius,
        mount_radius=mount,
        motor_constant=e[f"back_emf_{k + 1}"].value / (n * m.ke) - 1.0,
        motor_resistance=e[f"motor_resistance_{k + 1}"].value / m.resistance - 1.0)
        for k in range(3))
    coulomb = e["coulomb_friction"].value / n
    ratio = m.stiction / m.coulomb_friction if m.coulomb_friction else 1.0
    motor = replace(m, coulomb_friction=coulomb, stiction=coulomb * ratio,
                    backlash=e["backlash"].value)  # the viscous friction stays the design's
    build = RobotBuild(wheels=wheels,  # type: ignore[arg-type]
                       com_offset=(e["com_x"].value, e["com_y"].value))
    return replace(design, motor=motor, inertia=e["body_inertia"].value, build=build,
                   tolerances=ManufacturingTolerances.none())


def truth_values(robot: RobotParams) -> dict[str, float]:
    """The values the fit estimates, of a robot whose plant is known (a simulated one):
    what a fit of it should find, by the fit's names."""
    p = dm.params_for(robot)
    out = {name: float(p[idx]) for name, idx in zip(DRIVE_NAMES, _DRIVE_INDEX, strict=True)}
    for k in range(3):
        out[f"wheel_radius_{k + 1}"] = float(p[dm.P_RADIUS + k])
        out[f"motor_resistance_{k + 1}"] = float(p[dm.P_R + k] - robot.driver.on_resistance)
    out["wheel_base"] = float(p[dm.P_BASE])
    return out
