"""PID gain tuning for the U-bot, as a team server does it over a robot's link.

- :mod:`.session`: the team server's side of a tuning experiment (gains set, step tests and
  Section 4 moves run over the link; the robot's tuning protocol, Sec. 3.3).
- :mod:`.features`: what an experiment measures and what it costs (pure arithmetic).
- :mod:`.env`: ``UbotPidTuning``, the gymnasium env in which an action is a gain set.
- :mod:`.search`: the Optuna search over that env (``tune`` extra).
- :mod:`.classical`: SIMC and Ziegler–Nichols gains from identified loop plants (``tune``).
- :mod:`.report`: gain sets side by side on the Section 4 protocol, with plots.

See docs/tuning.md.
"""
