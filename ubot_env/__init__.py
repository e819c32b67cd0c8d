"""The U-bot's world and its RL faces: field, plant, vision, links, the 2v2 match and its envs.

Importing the package registers its gymnasium envs (``GYMNASIUM_IDS`` below: the single-
agent views of the match and the PID-tuning env); the 2v2 PettingZoo env is
``ubot_env.soccer.parallel_env()`` (AEC: ``ubot_env.soccer.env()``).
"""

import gymnasium

import ubot_compiled

ubot_compiled.activate(__name__, __path__)  # before any compiled module is imported

GYMNASIUM_IDS = {"UbotSoccerSingle-v0": "ubot_env.single_agent:UbotSoccerSingle",
                 "UbotSoccerScore-v0": "ubot_env.single_agent:make_score_env",
                 "UbotPidTuning-v0": "ubot_env.tuning.env:UbotPidTuning"}

for _id, _entry in GYMNASIUM_IDS.items():
    if _id not in gymnasium.envs.registration.registry:
        gymnasium.register(_id, entry_point=_entry)
