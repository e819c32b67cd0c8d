"""The data files that ship inside the packages, found with ``importlib.resources``.

A tool or test never reaches for ``docs/`` or ``configs/`` of a source checkout: an installed
wheel has neither. Each file is package data (``pyproject.toml``), read where it was
installed:

- ``ubot_env/data/tuned_gains.json``: the PID gain search's result (docs/tuning.md),
  :data:`TUNED_GAINS`;
- ``agents/policies/residual_ppo.zip``: the shipped trained team (``agents.learned``);
- ``agents/configs/*.toml``: the training configs that made it (``agents.training``);
- ``fieldlink/*.proto``: the SSL-Vision messages our ``_pb2`` module was made from.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path


def shipped_file(package: str, relative: str) -> Path:
    """The path of ``relative`` (``/``-separated) inside the installed ``package``.

    The packages install as plain folders (setuptools' wheels), so the resource is a file
    on disk that any library can open by name; a zipped install would not be, and says so.
    """
    resource = importlib.resources.files(package).joinpath(*relative.split("/"))
    if not isinstance(resource, Path):
        raise RuntimeError(f"{package}/{relative} is not a file on disk ({resource!r}): "
                           f"install ubot-soccer unzipped")
    return resource


TUNED_GAINS = shipped_file("ubot_env", "data/tuned_gains.json")
"""The searched gains and set-point shaping, a ``FirmwareConfig`` file (``--apply tuned``)."""
