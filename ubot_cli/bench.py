"""One benchmark of the whole stack, bare physics to PPO training, in one run; table and JSON.

    python -m ubot_cli.bench                      # 30 s of match per row, best of 3
    python -m ubot_cli.bench --seconds 10 --repeats 1 --json out/bench.json

On one core, each as µs per 20 ms tick, real-time factor and ratio to bare
pymunk stepping the same bodies:

* bare pymunk; the plant (drives, dribblers, ball); plant + four firmwares with
  links and vision (``Arena``); the full 2v2 env (``env.step``: physics, four
  firmwares, vision, links, referee, observations, rewards) with baseline
  actions, the same in plain Python (a subprocess with ``UBOT_PURE_PYTHON=1``,
  to show what the mypyc build gives), and with random actions. The teams'
  own time (the baseline's ``act``) is a column of its own, not the stack's;
* PPO training (SB3, one match in process, one torch thread): robot-decisions
  per second, rollouts and updates together.

Then, over both cores: SB3 ``SubprocVecEnv`` scaling (1 and 2 match processes,
random actions); PPO as training runs it (4 matches, the residual on the baseline,
n_steps 512, batch 1024, 5 epochs) against the baseline and in self-play, by SB3's loop
(one process a match) and in the match processes (``rollout_workers``, two matches a
process), robot-decisions per second while collecting and overall (updates
included); PPO as the pure recipe trains (``pure_ppo.toml``), its rollouts collected by
SB3's loop and in the match processes (``rollout_workers``; one match a process, and two),
with the ratios; env
``reset`` time; and a pyinstrument profile of the env step with baseline actions
(``--profile``, an HTML file, the top of it printed).
Goals (issue 8): the full stack ≥ 100× real time on one core; PPO against the baseline
≥ 3000 robot-decisions/s over both cores (issue 23: updates included). The 2v2 env
beside VMAS and rSoccer, in one run: ``python -m ubot_cli.bench_peers``
(docs/performance.md).
"""

from __future__ import annotations

from pathlib import Path

import ubot_compiled as compiled
from agents.benchmark import (
    TICK_S,
    bench_env,
    bench_ppo,
    bench_ppo_both_cores,
    bench_recipe_ppo,
    bench_vec_scaling,
    env_row,
    plain_python_row,
)
from ubot_cli import cli
from ubot_cli.bench_table import (
    TIMING_COLUMNS,
    check_json_output,
    print_table,
    report_goal,
    write_json,
)
from ubot_env.benchmark import (
    add_ratios,
    bench_arena,
    bench_bare,
    bench_plant,
    bench_reset,
    best_us_per_tick,
    duty_table,
    target_table,
)

DECISION_S = 0.100  # s; the env's default decision (5 ticks)
GOAL_STACK_RTF = 100.0
GOAL_PPO_DECISIONS = 3000.0


def profile_env(seconds: float, path: Path) -> str:
    """A pyinstrument profile of a baseline match's env steps; HTML to ``path``."""
    from pyinstrument import Profiler

    profiler = Profiler(interval=0.0005)
    profiler.start()
    bench_env(seconds, "baseline", "baseline", 1, "ssl")
    profiler.stop()
    path.parent.mkdir(parents=True, exist_ok=True)
    cli.write_atomically(path, profiler.output_html())
    return profiler.output_text(unicode=False, color=False)


# the pure recipe's PPO rows: (name, rollout_workers, match processes; 0: one a match)
RECIPE_ROWS = (("SB3's loop, 4 processes", False, 0),
               ("rollout_workers, 4 processes", True, 0),
               ("rollout_workers, 2 matches a process", True, 2))
# the residual's: (name, opponent, rollout_workers, match processes)
RESIDUAL_ROWS = (("vs baseline, SB3's loop, 4 processes", "baseline", False, 0),
                 ("vs baseline, rollout_workers, 2 a process", "baseline", True, 2),
                 ("self-play, SB3's loop, 4 processes", "self", False, 0),
                 ("self-play, rollout_workers, 2 a process", "self", True, 2))

def main(argv: list[str] | None = None) -> dict:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=cli.positive_float, default=30.0,
                        help="match time per row")
    parser.add_argument("--repeats", type=cli.positive_int, default=3,
                        help="best of this many runs")
    parser.add_argument("--ppo-decisions", type=cli.positive_int, default=8192,
                        help="robot-decisions of PPO training to time")
    parser.add_argument("--vec-steps", type=cli.positive_int, default=300,
                        help="env steps per match process in the scaling test")
    parser.add_argument("--ppo-rollouts", type=cli.positive_int, default=3,
                        help="timed PPO rollouts (after a warm-up one) over both cores")
    parser.add_argument("--profile", type=Path, default=Path("out/bench_profile.html"))
    parser.add_argument("--no-profile", action="store_true")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    check_json_output(parser, args.json)
    if not args.no_profile:
        cli.check_output_file(parser, "--profile", args.profile, suffixes=(".html",))
    if args.seconds < 10 * DECISION_S:
        parser.error(f"--seconds: at least {10 * DECISION_S:g} s of match per row (got "
                     f"{args.seconds:g})")

    ticks = int(args.seconds / TICK_S)
    duties = duty_table(ticks)
    targets = target_table(ticks)
    bench_plant(50, duties)  # compile the plant's kernel and warm up
    print(f"firmware and link modules: {compiled.state()}")

    rows: dict[str, dict] = {
        "bare pymunk": {"us_per_tick": best_us_per_tick(lambda: bench_bare(ticks), ticks,
                                                        args.repeats)},
        "plant": {"us_per_tick": best_us_per_tick(lambda: bench_plant(ticks, duties), ticks,
                                                  args.repeats)},
        "plant + 4 firmwares (Arena)": {"us_per_tick": best_us_per_tick(
            lambda: bench_arena(ticks, targets), ticks, args.repeats)},
        "2v2 env, baseline actions": env_row("baseline", "baseline", args.seconds,
                                             args.repeats),
    }
    if compiled.state().active:
        rows["  the same, plain Python"] = plain_python_row(args.seconds, args.repeats)
    rows["2v2 env, random actions"] = env_row("random", "random", args.seconds, args.repeats)
    ppo = bench_ppo(args.ppo_decisions)
    # a decision is 5 ticks of one robot's match, shared by two robots: per tick of the match
    rows["PPO training (1 match)"] = {"us_per_tick": 1e6 / ppo * 2 * TICK_S / DECISION_S,
                                      "decisions_per_s": ppo}
    add_ratios(rows, TICK_S, {"ratio_to_bare": "bare pymunk"})
    print(f"one core, {args.seconds:.0f} s of match per row, best of {args.repeats}, ssl vision")
    print_table(rows, (*TIMING_COLUMNS, ("env steps/s", "env_steps_per_s", ".0f"),
                       ("teams µs/tick", "teams_us_per_tick", ".1f"),
                       ("decisions/s", "decisions_per_s", ".0f")), name_width=30)

    one, two = (bench_vec_scaling(n, args.vec_steps) for n in (1, 2))
    print(f"SB3 SubprocVecEnv, random actions: 1 process {one:.0f} env steps/s, "
          f"2 processes {two:.0f} ({two / one:.2f}×)")
    ppo_runs = {name: bench_ppo_both_cores(opponent, args.ppo_rollouts,
                                           rollout_workers=workers, match_processes=processes)
                for name, opponent, workers, processes in RESIDUAL_ROWS}
    print("PPO over both cores (4 matches, the residual on the baseline), robot-decisions/s:")
    for name, rates in ppo_runs.items():
        print(f"  {name:<38} collecting {rates['collecting']:6.0f}   overall (with updates) "
              f"{rates['overall']:6.0f}")
    recipe = {name: bench_recipe_ppo("pure_ppo", args.ppo_rollouts, workers, processes)
              for name, workers, processes in RECIPE_ROWS}
    print("PPO as the pure recipe trains (pure_ppo.toml: ego features, 2×256 ReLU, 4 matches "
          "vs baseline), robot-decisions/s:")
    for name, rates in recipe.items():
        print(f"  {name:<38} collecting {rates['collecting']:6.0f}   overall (with updates) "
              f"{rates['overall']:6.0f}")
    base = recipe[RECIPE_ROWS[0][0]]["overall"]
    print("  overall, × SB3's loop: " + ", ".join(
        f"{name} {rates['overall'] / base:.2f}×" for name, rates in list(recipe.items())[1:]))
    reset_s = bench_reset(5)
    print(f"env reset: {reset_s * 1e3:.1f} ms")
    extra = {"vec_env_steps_per_s_1": one, "vec_env_steps_per_s_2": two,
             "vec_scaling": two / one, "reset_ms": reset_s * 1e3,
             "ppo_decisions_per_s_one_core": ppo, "ppo_both_cores": ppo_runs,
             "ppo_pure_recipe": recipe,
             "compiled": str(compiled.state())}
    report_goal("full 2v2 stack (env.step, baseline actions)",
                rows["2v2 env, baseline actions"]["real_time_factor"], GOAL_STACK_RTF)
    # the goal is against the baseline: every row but self-play's
    against = {**{name: rates for name, rates in ppo_runs.items()
                  if not name.startswith("self-play")},
               **{f"pure recipe, {name}": rates for name, rates in recipe.items()}}
    fastest = max(against, key=lambda name: against[name]["overall"])
    best = against[fastest]["overall"]
    print(f"goal: PPO against the baseline ≥ {GOAL_PPO_DECISIONS:.0f} robot-decisions/s over "
          f"both cores — {'met' if best >= GOAL_PPO_DECISIONS else 'NOT met'} "
          f"(best overall {best:.0f}: {fastest})")
    if not args.no_profile:
        text = profile_env(min(args.seconds, 10.0), args.profile)
        lines = text.splitlines()
        first = next((i for i, line in enumerate(lines) if "UbotSoccer2v2.step" in line), 0)
        print(f"profile of the env step (all of it: {args.profile}):")
        print("\n".join(lines[first:first + 30]))
    write_json(args.json, {**rows, "both_cores": extra})
    return {"rows": rows, **extra}


if __name__ == "__main__":
    cli.run(main)
