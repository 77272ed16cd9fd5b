"""Locate the package's shared files (URDF, config) on every supported install layout."""

import os
from pathlib import Path
import sys

PACKAGE = 'force_guided_assembly'


class ResourceNotFound(FileNotFoundError):
    """A shared file of the package is not installed where any layout would put it."""


def share_dir_candidates() -> list:
    """Share folders to look in: the ament index, this interpreter's prefix, the source tree."""
    candidates = []
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / 'share' / PACKAGE)
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE)
    candidates.append(Path(__file__).resolve().parents[1])
    return candidates


def share_file(relative: str) -> Path:
    """Return the path of `relative` (e.g. 'urdf/adept_one.urdf') in the package's share."""
    tried = []
    for base in share_dir_candidates():
        path = base / relative
        if path.is_file():
            return path
        tried.append(str(path))
    raise ResourceNotFound(f"'{relative}' not found; looked in: {', '.join(tried)}")


def resolve(path_or_relative: str) -> Path:
    """Return an absolute file path as is, or look a relative one up in the share."""
    path = Path(path_or_relative)
    if path.is_absolute():
        if not path.is_file():
            raise ResourceNotFound(f"'{path}' does not exist")
        return path
    if path.is_file():
        return path.resolve()
    return share_file(path_or_relative)
