"""What a team server is: the program that sees the field and tells its robots what to do.

Both team servers of this project are built from these parts: the simulated one inside the
2v2 env (``ubot_env.soccer``) and the one on a real field (``fieldlink.field_team``).

- :mod:`.client`: ``RobotClient``, the team server's end of one robot's link (command and
  status packets, vision ages, the tuning protocol), on any ``Transport``.
- :mod:`.state`: ``TeamServerState``, a team server's bookkeeping for its agents: the vision
  tracker, the status packets, ball handling, action checks, the observations.
- :mod:`.observation`: the vision tracker, the observation vector, the action codec.
- :mod:`.team_frame`: the teams and their frames (each team attacks +x in its own).
- :mod:`.field`: the field's lines as a team server knows them (``FieldLayout``).
- :mod:`.formation`: the kick-off formations (the simulated referee's and a field's alike).
- :mod:`.vision`: ``VisionFrame``, one camera frame as a team server receives it.
- :mod:`.tuning_session`, :mod:`.tuning_features`: PID tuning experiments over a link and
  what they measure.

It needs numpy and ``controllers/`` only: importing it imports neither the simulator
(pymunk, numba) nor an RL library (gymnasium, pettingzoo, torch); a test checks this.
"""

import ubot_compiled

ubot_compiled.activate(__name__, __path__)  # before any compiled module is imported
