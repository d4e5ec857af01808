"""What the installed package carries: its version, the MuJoCo model, the examples, the
documents (``docs/method.md``), its data.

An installed wheel holds the model, the example scenarios and the documents inside the package
(``rrins_mj/models``, ``rrins_mj/examples``, ``rrins_mj/docs``); a source checkout (or an
editable install) keeps them at the top of the repository (``models/``, ``examples/``,
``docs/``), where users look for them. The functions here find either, so no other module
needs to know.

The version comes from the installed distribution's metadata (``pyproject.toml`` is its one
source); a bare checkout that was never installed reports ``0+unknown``.
"""

from __future__ import annotations

import importlib.metadata
import os
from pathlib import Path

from rrins_mj.core.exceptions import ModelError

__all__ = [
    "DISTRIBUTION", "MODEL_DIR_ENV", "package_version", "model_dir", "examples_dir",
    "DOCUMENTS", "docs_dir", "document", "data_dir", "regress_dir", "inside_installed_package",
]

#: Distribution name on PyPI.
DISTRIBUTION = "rrins-mj"
#: Environment variable overriding the model directory.
MODEL_DIR_ENV = "RRINS_MJ_MODEL_DIR"

_PACKAGE_DIR = Path(__file__).resolve().parents[1]  # rrins_mj/, this file is rrins_mj/io/
_REPO_DIR = _PACKAGE_DIR.parent


def package_version() -> str:
    """The installed version of rrins-mj (``"0+unknown"`` when it is not installed)."""
    try:
        return importlib.metadata.version(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        return "0+unknown"


def _bundled(name: str) -> Path:
    """``rrins_mj/<name>`` in a wheel, else ``<repo>/<name>`` in a checkout."""
    inside = _PACKAGE_DIR / name
    return inside if inside.is_dir() else _REPO_DIR / name


def model_dir() -> Path:
    """Directory holding the gimbal model's ``rrins.xml`` and ``scene.xml``.

    ``$RRINS_MJ_MODEL_DIR`` if set, else the model shipped with the package.

    Raises
    ------
    ModelError
        If the directory or ``rrins.xml`` is missing (the message says where it looked).
    """
    env = os.environ.get(MODEL_DIR_ENV)
    path = Path(env) if env else _bundled("models") / "rrins"
    if not (path / "rrins.xml").is_file():
        where = f"${MODEL_DIR_ENV}={env!r}" if env else "the package's model directory"
        raise ModelError(
            f"MuJoCo model not found: {path / 'rrins.xml'} does not exist ({where}); "
            f"reinstall rrins-mj, or set {MODEL_DIR_ENV} to the directory holding rrins.xml "
            "and scene.xml")
    return path


def examples_dir() -> Path:
    """Directory of the example scenario files (``*.toml``)."""
    return _bundled("examples")


#: The documents shipped with the package (cited as ``docs/<name>.md``), name -> what it holds.
DOCUMENTS = {"method": "the method: the measurement model, the estimators, the verdicts, "
                       "alignment, fault detection, navigation (cited as docs/method.md §N)",
             "architecture": "how the package is put together and where a change goes",
             "changelog": "what changed in each release"}
#: File names other than ``<name>.md`` (the changelog keeps its conventional name; in the
#: repository, the one in the docs folder is a link to the top-level ``CHANGELOG.md``).
_DOCUMENT_FILES = {"changelog": "CHANGELOG.md"}


def docs_dir() -> Path:
    """Directory of the documents the messages and reports cite (``method.md``, ...)."""
    return _bundled("docs")


def document(name: str) -> Path:
    """The shipped document ``name`` (a key of :data:`DOCUMENTS`), e.g. ``docs/method.md``.

    Raises
    ------
    ModelError
        If the package does not hold it (a broken installation; the message says where).
    """
    path = docs_dir() / _DOCUMENT_FILES.get(name, f"{name}.md")
    if name not in DOCUMENTS or not path.is_file():
        raise ModelError(f"document {name!r} not found at {path}: reinstall rrins-mj")
    return path


def data_dir() -> Path:
    """The package's data directory (fitted slew-time model, regression references)."""
    return _PACKAGE_DIR / "data"


def regress_dir() -> Path:
    """Directory of the regression reference scenarios and their golden results."""
    return data_dir() / "regress"


#: Folders that hold installed packages (a path inside one belongs to an installation).
_INSTALL_FOLDERS = ("site-packages", "dist-packages")


def inside_installed_package(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` lies in an installed package rather than in a source checkout.

    That is: a folder of the path is ``site-packages`` or ``dist-packages``, or the path is
    inside this package's directory and no ``pyproject.toml`` sits beside the package (an
    editable install of a checkout has one).
    """
    p = Path(path).resolve()
    if any(part in _INSTALL_FOLDERS for part in p.parts):
        return True
    return p.is_relative_to(_PACKAGE_DIR) and not (_REPO_DIR / "pyproject.toml").is_file()
