"""Temporary files and folders named after the process that owns them, and the sweep that removes
those of processes that are gone.

Every temporary name mip makes carries its process id: ``.out.mcap.<pid>.<random>.tmp`` beside an
output, ``mip-stdin-<pid>-<random>.log`` (a spooled standard input) and ``mip-plan-<pid>-<random>/``
(in-process stages) in the temporary folder. An interrupted run (Ctrl-C, SIGTERM) removes its own
on the way out; a killed one (SIGKILL, a power cut) cannot, so :func:`sweep` removes what belongs
to a process id that no longer runs. A live process's files are never touched, so two pipelines
running side by side do not disturb each other; a reused pid only delays the sweep.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

_OUTPUT_TEMP = re.compile(r"^\..+\.(?P<pid>\d+)\.[^.]+\.tmp$")
_SCRATCH = re.compile(r"^mip-(?:stdin|plan|flowmap)-(?P<pid>\d+)-.+$")


def output_temp_prefix(target_name: str) -> str:
    """The ``mkstemp`` prefix of a temporary output beside ``target_name``."""
    return f".{target_name}.{os.getpid()}."


def scratch_prefix(kind: str) -> str:
    """The ``mkstemp``/``mkdtemp`` prefix of a scratch file of ``kind`` in the temporary folder."""
    return f"mip-{kind}-{os.getpid()}-"


@contextmanager
def scratch_dir(kind: str) -> Iterator[Path]:
    """A temporary folder removed on exit, interrupted or not (see the module doc for its name)."""
    with tempfile.TemporaryDirectory(prefix=scratch_prefix(kind)) as name:
        yield Path(name)


def umask() -> int:
    """The process's umask (read by setting and restoring it: POSIX has no getter)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive, and not ours to judge
        return True
    return True


def _remove(path: Path) -> bool:
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    except FileNotFoundError:
        return False
    except OSError:
        return False
    return True


def sweep(folder: str | os.PathLike[str], *, recursive: bool = False) -> list[Path]:
    """Remove mip's temporary files and folders in ``folder`` whose process has ended; returns
    what was removed. ``recursive`` also looks in subfolders (a benchmark's output tree)."""
    root = Path(folder)
    removed: list[Path] = []
    try:
        entries = list(root.rglob(".*.tmp") if recursive else root.iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = _OUTPUT_TEMP.match(entry.name) or (None if recursive else _SCRATCH.match(entry.name))
        if match is None or _alive(int(match.group("pid"))):
            continue
        if _remove(entry):
            removed.append(entry)
    return removed


def sweep_temp_folder() -> list[Path]:
    """:func:`sweep` of the system's temporary folder (spools and in-process stage folders)."""
    return sweep(tempfile.gettempdir())


__all__ = ["umask", "output_temp_prefix", "scratch_prefix", "scratch_dir", "sweep", "sweep_temp_folder"]
