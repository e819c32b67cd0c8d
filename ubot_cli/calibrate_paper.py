"""Search the unknowns of the U-bot's defaults against the paper's Section 4 bands (Optuna).

    python -m ubot_cli.calibrate_paper --trials 200 --storage sqlite:///out/calibration.db
    python -m ubot_cli.calibrate_paper --show          # the best so far
    python -m ubot_cli.calibrate_paper --check-seeds 0-9   # the defaults on other seeds

The knobs and the objective are in ``ubot_env.paper_calibration``; the study is stored so
it resumes, and several processes may share it (``--workers``). The result is written into
the defaults by hand, with the loss it had, in docs/calibration.md.
"""

from __future__ import annotations

import json
import multiprocessing
from pathlib import Path

from ubot_cli import cli
from ubot_env.paper_calibration import KNOBS, default_values, evaluate

DEFAULT_STORAGE = "sqlite:///out/calibration.db"


def _storage(parser: cli.ArgumentParser, url: str | None) -> str:
    """The storage URL, checked before any trial (the default's folder is made)."""
    from ubot_env.tuning.search import storage_problem

    if url is None:
        Path("out").mkdir(exist_ok=True)
        return DEFAULT_STORAGE
    problem = storage_problem(url)
    if problem:
        parser.error(f"--storage: {problem}")
    return url


def _open(parser: cli.ArgumentParser, storage: str, name: str, create: bool):
    """The study (``create``: made if missing), or one line naming what was wrong."""
    import optuna
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import SQLAlchemyError

    from ubot_env.tuning.search import shown_url

    parsed = make_url(storage)
    if not create and parsed.get_backend_name() == "sqlite" and \
            not Path(parsed.database or "").is_file():  # opening it would make one
        parser.error(f"--storage: no database at {shown_url(storage)}")
    try:
        if create:
            return _study(storage, name)
        return optuna.load_study(study_name=name, storage=storage)
    except KeyError:
        parser.error(f"--study: no study {name!r} in {shown_url(storage)}")
    except SQLAlchemyError as error:
        parser.error(f"--storage: cannot open {shown_url(storage)}: "
                     f"{getattr(error, 'orig', None) or error}")


def _study(storage: str, name: str):
    import optuna

    from ubot_env.tuning.search import tpe_sampler

    return optuna.create_study(storage=storage, study_name=name, direction="minimize",
                               load_if_exists=True, sampler=tpe_sampler(multivariate=True))


def _work(storage: str, name: str, trials: int, seeds: tuple[int, ...], tries: int) -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = _study(storage, name)

    def objective(trial) -> float:
        values = {k.name: trial.suggest_float(k.name, k.low, k.high, log=k.log) for k in KNOBS}
        loss, details = evaluate(values, seeds, tries)
        trial.set_user_attr("misses", details)
        print(f"trial {trial.number}: loss {loss:.3f} {json.dumps(values)} misses {details}",
              flush=True)
        return loss

    study.optimize(objective, n_trials=trials)


def _checks(job: tuple[int, int]) -> list[tuple[str, str, float, bool]]:
    from ubot_env.section4 import run_columns
    from ubot_env.section4_bands import check_bands

    seed, tries = job
    return [(c.band.key, c.profile, c.value, c.ok)
            for c in check_bands(run_columns(tries=tries, seed=seed))]


def check_seeds(seeds: range, tries: int, workers: int) -> str:
    """The shipped defaults on several protocol seeds: per row, how many seeds put it in its
    band, and the values outside it."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers) as pool:
        runs = dict(zip(seeds, pool.map(_checks, [(s, tries) for s in seeds]), strict=True))
    rows = ["| row | column | in band | values outside it (seed: value) |",
            "| --- | --- | --- | --- |"]
    keys = list(dict.fromkeys((k, p) for checks in runs.values() for k, p, _, _ in checks))
    for key, profile in keys:
        found = {seed: (v, ok) for seed, checks in runs.items()
                 for k, p, v, ok in checks if (k, p) == (key, profile)}
        misses = ", ".join(f"{seed}: {v:.3g}" for seed, (v, ok) in found.items() if not ok)
        rows.append(f"| {key} | {profile} | {sum(ok for _, ok in found.values())}/"
                    f"{len(found)} | {misses} |")
    whole = [seed for seed, checks in runs.items() if all(ok for *_, ok in checks)]
    return "\n".join(rows) + (f"\n\nEvery row in its band: seeds {whole} "
                              f"({len(whole)} of {len(runs)}).")


def main(argv: list[str] | None = None) -> int:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=cli.positive_int, default=100,
                        help="trials per worker")
    parser.add_argument("--workers", type=cli.positive_int, default=2)
    parser.add_argument("--seeds", default="0,1", help="protocol seeds per trial")
    parser.add_argument("--tries", type=cli.positive_int, default=20)
    parser.add_argument("--storage", help=f"Optuna storage URL (default: {DEFAULT_STORAGE})")
    parser.add_argument("--study", default="section4")
    parser.add_argument("--enqueue-defaults", action="store_true",
                        help="evaluate the shipped defaults first")
    parser.add_argument("--show", action="store_true", help="print the best trial and stop")
    parser.add_argument("--check-seeds", metavar="A-B", help="no search: run the shipped "
                        "defaults on protocol seeds A..B and say how often each row is in band")
    args = parser.parse_args(argv)
    try:
        seeds = tuple(int(s) for s in args.seeds.split(","))
    except ValueError:
        parser.error(f"--seeds must be integers separated by commas (got {args.seeds!r})")
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        parser.error(f"--seeds must be distinct integers >= 0 (got {args.seeds!r})")
    if args.check_seeds:
        try:
            first, last = (int(v) for v in args.check_seeds.split("-"))
        except ValueError:
            parser.error(f"--check-seeds must be A-B, two integers (got {args.check_seeds!r})")
        if not 0 <= first <= last:
            parser.error(f"--check-seeds: A-B needs 0 <= A <= B (got {args.check_seeds!r})")
        print(check_seeds(range(first, last + 1), args.tries, args.workers))
        return 0
    storage = _storage(parser, args.storage)
    study = _open(parser, storage, args.study, create=not args.show)
    if args.show:
        done = [t for t in study.trials if t.value is not None]
        if not done:
            print("no finished trials yet")
            return 0
        best = study.best_trial
        print(f"best of {len(done)}: trial {best.number}, loss {best.value:.3f}")
        print(json.dumps(best.params, indent=1))
        print("misses:", best.user_attrs.get("misses"))
        return 0
    if args.enqueue_defaults:
        # Evaluated here, before the workers start: two workers would both take an
        # enqueued trial from a shared SQLite study.
        study.enqueue_trial(default_values())
        _work(storage, args.study, 1, seeds, args.tries)
    procs = [multiprocessing.Process(target=_work, args=(storage, args.study, args.trials,
                                                         seeds, args.tries))
             for _ in range(args.workers)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    return 0


if __name__ == "__main__":
    cli.run(main)
