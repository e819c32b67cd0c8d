"""The two forms of ``UbotSoccer2v2``'s infos: ``"rich"`` (the default) and ``"flat"``.

Rich, per agent: ``reward_terms`` (term -> unweighted value), ``events`` (this step's
``MatchEvent``s), ``score`` ((blue, yellow)) and ``match_time_s``: what a person reads.

Flat, per agent, the same facts as one finite number per key, with the same keys at every
reset and step (:data:`FLAT_INFO_KEYS`), which is what tensor libraries need to build specs
and buffers once (TorchRL's ``PettingZooWrapper`` makes one tensor per info key; SuperSuit and
SB3 stack them): ``reward_<term>`` per reward term, ``score_blue``, ``score_yellow``,
``match_time_s``, and ``events_<kind>``, how many events of each kind this step saw.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ubot_env.referee import EVENT_KINDS
from ubot_env.rewards import REWARD_TERMS

INFO_FORMATS = ("rich", "flat")
FLAT_INFO_KEYS = (*(f"reward_{term}" for term in REWARD_TERMS), "score_blue", "score_yellow",
                  "match_time_s", *(f"events_{kind}" for kind in EVENT_KINDS))


def flat_info(info: Mapping[str, Any]) -> dict[str, float | int]:
    """One agent's rich info as numbers at the keys :data:`FLAT_INFO_KEYS`, in that order."""
    terms = info["reward_terms"]
    kinds = [event.kind for event in info["events"]]
    blue, yellow = info["score"]
    flat: dict[str, float | int] = {f"reward_{term}": float(terms[term]) for term in REWARD_TERMS}
    flat.update(score_blue=int(blue), score_yellow=int(yellow),
                match_time_s=float(info["match_time_s"]))
    flat.update({f"events_{kind}": kinds.count(kind) for kind in EVENT_KINDS})
    return flat
