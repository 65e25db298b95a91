"""Provenance of the derived data (corpus fits, command bases, audits, held-out reports): the
parameters of the configuration files that define the model and the fitter and their hash
(:func:`config_hash`: comments, layout and the sections a fit does not read leave it
unchanged), the hash of the configuration an older fits table was made with
(:func:`fits_config_hash`), the git commit of the checkout and the UTC time.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import subprocess

from vocaltract.paths import CONFIG_DIR, DATA_DIR, checkout_root

#: Files whose parameters define the model and the fitter (hashed into the provenance), by
#: the name hashed with them.
CONFIG_FILES = {"config/model.yaml": CONFIG_DIR / "model.yaml",
                "config/muscles.yaml": CONFIG_DIR / "muscles.yaml",
                "config/fit.yaml": CONFIG_DIR / "fit.yaml",
                "data/pb_geometry.yaml": DATA_DIR / "pb_geometry.yaml"}
#: Top-level sections of :data:`CONFIG_FILES` that a corpus fit does not read, left out of
#: :func:`config_hash`: the time integrator (a static fit never steps the model) and the
#: settings of ``bench fit`` (its solver list; ``baseline``: the previous fitter's, a section
#: of the configuration of older fits, removed since).
UNREAD_SECTIONS = {"config/model.yaml": ("integrator",),
                   "config/fit.yaml": ("benchmark", "baseline")}
#: Provenance value of ``config_sha256_of`` in fits whose ``config_sha256`` is
#: :func:`config_hash` (the parameters); before it, ``config_sha256`` hashed the files' bytes.
CONFIG_HASH_OF = "parameters"
#: Fits made before :data:`CONFIG_HASH_OF`: the SHA-256 of their configuration files' bytes
#: -> :func:`config_hash` of the same files. 2e80f39f...: the files of commit f83e600 (and
#: a208480), with which data/fits/corpus_{cocontraction,force}.npz were made (2026-12-17);
#: tests/core/test_fit_corpus.py recomputes both hashes from git.
BYTE_HASHES = {
    "2e80f39f53b63c4881f24a5c91182b2bbb611b6c73ab543397b6a159980af0a1":
    "19d617b2b864ca60e829add77d568e252f46bdfe48f71ad2c80917d4d501dae8"}


def config_parameters(texts: dict[str, str] | None = None) -> dict:
    """The parameters of :data:`CONFIG_FILES` that a corpus fit reads: each file parsed,
    without its :data:`UNREAD_SECTIONS`, by its name (files that do not exist are left
    out). ``texts`` (name -> YAML text) replaces the files, e.g. with an older commit's."""
    import yaml

    if texts is None:
        texts = {rel: path.read_text() for rel, path in CONFIG_FILES.items() if path.exists()}
    out = {}
    for rel, text in texts.items():
        doc = yaml.safe_load(text)
        if isinstance(doc, dict):
            doc = {k: v for k, v in doc.items() if k not in UNREAD_SECTIONS.get(rel, ())}
        out[rel] = doc
    return out


def config_hash(texts: dict[str, str] | None = None) -> str:
    """SHA-256 of :func:`config_parameters` (canonical JSON: sorted keys): comments, layout
    and the sections a fit does not read leave it unchanged, any parameter it reads
    changes it."""
    canonical = json.dumps(config_parameters(texts), sort_keys=True, separators=(",", ":"),
                           default=str)
    return hashlib.sha256(canonical.encode()).hexdigest()


def fits_config_hash(provenance: dict) -> str | None:
    """:func:`config_hash` of the configuration a fits table was made with, from its
    provenance (older tables through :data:`BYTE_HASHES`); None if unknown."""
    stored = provenance.get("config_sha256")
    if provenance.get("config_sha256_of") == CONFIG_HASH_OF:
        return stored
    return BYTE_HASHES.get(stored)


def git_commit() -> str | None:
    """HEAD commit of the checkout (with ``+dirty`` if the tree has changes), or None outside
    a git checkout (an installed package)."""
    root = checkout_root()
    if root is None:
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"],
                              capture_output=True, text=True, timeout=10, check=True)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=10)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second (``2026-12-21T19:16:46Z``)."""
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
