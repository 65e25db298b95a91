"""Where the model's configuration and data are found: package data, or folders you name.

The core reads its parameters (``config/``: model.yaml, muscles.yaml, fit.yaml,
experiments.yaml, trajectories/) and its data (``data/``: PB geometry, Maeda's PB table,
the corpus, fits and command bases) from two folders:

- ``VOCALTRACT_CONFIG_DIR`` / ``VOCALTRACT_DATA_DIR`` when set (read once, at import), e.g.
  to run on a modified copy of the parameters;
- otherwise the package's own data, ``vocaltract/_config`` and ``vocaltract/_data``
  (:mod:`importlib.resources`). In the repository these are symbolic links to the
  top-level ``config/`` and ``data/`` folders, so an editable install reads the checkout;
  a built wheel (``pip install packages/vocaltract``) carries copies of the files.

Nothing outside these two folders is read, but for the definitions of the project's ROS
messages (``vocaltract/_msgs``, in the repository a link to ``msgs/vocaltract_msgs/msg``):
the core writes bags of them (:mod:`vocaltract.io.bag.messages`).
"""

import os
from importlib import resources
from pathlib import Path

import yaml

from vocaltract.errors import ConfigError


def _folder(variable: str, packaged: str) -> Path:
    value = os.environ.get(variable)
    if value:
        return Path(value).expanduser()
    return Path(str(resources.files(__package__).joinpath(packaged)))


CONFIG_DIR = _folder("VOCALTRACT_CONFIG_DIR", "_config")
DATA_DIR = _folder("VOCALTRACT_DATA_DIR", "_data")
#: The ``.msg`` definitions of vocaltract_msgs (package data).
MSG_DIR = Path(str(resources.files(__package__).joinpath("_msgs")))


def checkout_root() -> Path | None:
    """The repository checkout the data folder belongs to (its ``.git``), else None."""
    root = DATA_DIR.resolve().parent
    return root if (root / ".git").exists() else None


def display_path(path: Path | str) -> str:
    """``path`` relative to the checkout when inside it (for provenance), else absolute."""
    path, root = Path(path).resolve(), checkout_root()
    return str(path.relative_to(root) if root and path.is_relative_to(root) else path)


def read_yaml(path: Path | str, what: str):
    """Parse the YAML file ``path``; :class:`ConfigError` naming ``what`` if it cannot be read."""
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        hint = ("" if path.exists() else f" (the folder is {path.parent}; set "
                "VOCALTRACT_CONFIG_DIR or VOCALTRACT_DATA_DIR to point elsewhere)")
        raise ConfigError(f"cannot read {what} {path}: {exc}{hint}") from exc
