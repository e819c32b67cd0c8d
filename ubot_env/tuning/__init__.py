"""PID gain tuning for the U-bot in simulation, as a team server does it over a robot's link.

- :mod:`.env`: ``UbotPidTuning``, the gymnasium env in which an action is a gain set.
- :mod:`.search`: the Optuna search over that env (``tune`` extra).
- :mod:`.classical`: SIMC and Ziegler–Nichols gains from identified loop plants (``tune``).
- :mod:`.report`: gain sets side by side on the Section 4 protocol, with plots.

The experiments themselves are the team server's (``teamserver.tuning_session``, the same on
a real robot), and what they measure and cost is ``teamserver.tuning_features``. See
docs/tuning.md.
"""
