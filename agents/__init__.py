"""The teams (the scripted baseline, learned policies) and the training glue, on the envs'
public API. The baseline's decisions may run as mypyc-compiled copies of its modules
(``ubot_compiled``): it is the opponent of every training match."""

import ubot_compiled

ubot_compiled.activate(__name__, __path__)  # before any compiled module is imported
