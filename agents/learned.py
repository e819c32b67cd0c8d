"""A trained team policy: an SB3 model file played as a :class:`~agents.team.TeamPolicy`.

Both robots of the team share the one network (it was trained that way, see
``agents.training_env``): each decision their two observations go through it
as a batch of two, scaled by the same fixed :class:`ObservationScaler` as in
training. :func:`save_policy` stores, inside the SB3 zip, what the policy
needs to be played right (``POLICY_INFO_KEY``): the algorithm, whether its
targets are relative, its decision period and how it was made.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from agents.team import SHIPPED_TEAM_FILES, Actions, Observations, TeamSpec
from ubot_env.shipped import shipped_file

POLICY_INFO_KEY = "ubot_policy_info"
# The policies shipped in the package (docs/training.md says how each was made):
# make_team("trained") is the pure learned team (only the network at play time), and
# make_team("residual") the PPO correction on top of the baseline, which runs inside it.
SHIPPED_POLICIES = {name: shipped_file("agents", relative)
                    for name, relative in SHIPPED_TEAM_FILES.items()}
SHIPPED_POLICY = SHIPPED_POLICIES["trained"]
RESIDUAL_POLICY = SHIPPED_POLICIES["residual"]


def _algorithms() -> dict[str, Any]:
    import stable_baselines3 as sb3

    return {"PPO": sb3.PPO, "A2C": sb3.A2C, "SAC": sb3.SAC, "TD3": sb3.TD3, "DDPG": sb3.DDPG}


def save_policy(model: Any, path: str | Path, **info: Any) -> Path:
    """Save an SB3 ``model`` with the info a :class:`LearnedTeam` checks (JSON-able values)."""
    algorithm = type(model).__name__
    if algorithm not in _algorithms():
        raise ValueError(f"cannot save a {algorithm}; known algorithms: {sorted(_algorithms())}")
    setattr(model, POLICY_INFO_KEY, {"algorithm": algorithm, **info})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # collect_rollouts: agents.worker_rollouts' method on this model, not part of the policy
    model.save(path, include=[POLICY_INFO_KEY], exclude=["collect_rollouts"])
    return path if path.suffix == ".zip" else path.with_suffix(".zip")


def read_policy_info(path: str | Path) -> dict:
    """The info :func:`save_policy` stored (``{}`` for a plain SB3 file)."""
    from stable_baselines3.common.save_util import load_from_zip_file

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no policy file at {path}")
    data, _, _ = load_from_zip_file(path, device="cpu", load_data=True)
    return dict((data or {}).get(POLICY_INFO_KEY) or {})


def load_model(path: str | Path, device: str = "cpu") -> Any:
    """The SB3 model in ``path`` (its algorithm from the stored info, PPO by default)."""
    info = read_policy_info(path)
    name = info.get("algorithm", "PPO")
    algorithms = _algorithms()
    if name not in algorithms:
        raise ValueError(f"{path}: unknown algorithm {name!r}")
    return algorithms[name].load(path, device=device)


def check_match_fits(info: dict, spec: TeamSpec, path: str | Path) -> None:
    """Refuse a match that reads actions otherwise than the policy at ``path`` was trained
    for (relative or absolute targets, decision period), naming the difference."""
    wants_relative = bool(info.get("relative_targets", False))
    if spec.codec.relative != wants_relative:
        raise ValueError(f"{path} was trained with relative_targets={wants_relative}, "
                         f"but this match reads targets with relative={spec.codec.relative}")
    trained_s = info.get("decision_s")
    if trained_s is not None and abs(trained_s - spec.decision_s) > 1e-9:
        raise ValueError(f"{path} was trained to decide every {trained_s} s; this match "
                         f"decides every {spec.decision_s} s")


class LearnedTeam:
    """Plays a policy file: both robots through the shared network, deterministic by default."""

    def __init__(self, path: str | Path, deterministic: bool = True) -> None:
        self.path = Path(path)
        self.model = load_model(self.path)
        self.info = dict(getattr(self.model, POLICY_INFO_KEY, None) or {})
        self.policy = self.model.policy
        self.policy.set_training_mode(False)
        self.deterministic = deterministic
        self.scaler = None

    def __repr__(self) -> str:
        return f"LearnedTeam({str(self.path)!r})"

    def reset(self, spec: TeamSpec, seed: int | None = None) -> None:
        from agents.residual import ObservationScaler

        check_match_fits(self.info, spec, self.path)
        self.spec = spec
        self.scaler = ObservationScaler(spec.field)
        self.prior = None
        if self.info.get("prior"):
            from agents.residual import ResidualPrior

            self.prior = ResidualPrior(self.info["prior"], self.info["residual_scale"])
            self.prior.reset(spec, seed)
        if seed is not None:
            self.model.set_random_seed(seed)

    def act(self, observations: Observations) -> Actions:
        if self.scaler is None:
            raise RuntimeError("LearnedTeam.act before reset(spec)")
        if not observations:
            return {}
        agents = sorted(observations)
        batch = self.scaler(np.stack([observations[a] for a in agents]))
        if self.prior is not None:
            if tuple(agents) != tuple(self.spec.agents):
                raise ValueError(f"a residual policy needs both robots' observations "
                                 f"({self.spec.agents}), got {agents}")
            batch = self.prior.features(batch, self.prior.propose(observations))
        actions, _ = self.policy.predict(batch, deterministic=self.deterministic)
        if self.prior is not None:
            actions = self.prior.apply(actions)
        return {a: np.asarray(actions[i], np.float32) for i, a in enumerate(agents)}
