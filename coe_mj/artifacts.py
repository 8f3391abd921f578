"""Writing results: atomic files, one writer per folder, and the provenance (command, git revision,
machine) of every artifact.

A write that fails because the disk is full, over quota, read-only or failing, or because permission is
denied, is a :class:`~coe_base.errors.WriteError` naming the file (the CLI prints it on one line and exits
with status 3); the file it would have replaced is left as it was and no temporary file is left behind.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from coe_base.errors import ConfigError, WriteError

#: the errno values of a write that the disk or its permissions refused
WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO, errno.EACCES, errno.EPERM,
                          errno.EFBIG})
#: the advisory lock file of a folder that one process writes (:func:`folder_lock`)
LOCK = ".coe-mj.lock"


def write_error(path: str | os.PathLike, e: OSError) -> WriteError:
    """``e`` (one of :data:`WRITE_ERRNOS`) as the :class:`WriteError` of writing ``path``."""
    return WriteError(e.errno, f"cannot write {str(path)!r}: {e.strerror or e}")


#: the errno values of a path that is the wrong kind of thing: bad input (exit status 2)
PATH_ERRNOS = frozenset({errno.ENOTDIR, errno.EISDIR, errno.EEXIST, errno.ENAMETOOLONG, errno.ELOOP})


def path_error_status(e: OSError) -> int | None:
    """The exit status of an ``OSError`` that a bad path or a refusing disk raised where no writer or
    reader turned it into a one-line error first: 2 for a path that is the wrong kind of thing (missing,
    a file where a folder goes, a loop, a name too long), 3 for a disk that refuses (full, read-only,
    permission); None for anything else (a bug: its traceback is shown)."""
    if e.errno in PATH_ERRNOS or e.errno in (errno.ENOENT, errno.ENODEV, errno.ENXIO):
        return 2
    if e.errno in WRITE_ERRNOS:
        return 3
    return None


@contextmanager
def writing(path: str | os.PathLike) -> Iterator[None]:
    """Turn the disk's refusals (:data:`WRITE_ERRNOS`) while writing ``path`` into a :class:`WriteError`,
    and a path that cannot be a file or folder here (:data:`PATH_ERRNOS`: a file where a folder must be,
    a folder where the file goes, a name too long) into a :class:`ConfigError`."""
    try:
        yield
    except (WriteError, ConfigError):
        raise
    except OSError as e:
        if e.errno in WRITE_ERRNOS:
            raise write_error(path, e) from None
        if e.errno in PATH_ERRNOS:
            raise ConfigError(f"cannot write {str(path)!r}: {e.strerror} ({e.filename or path})") from None
        raise


def publish(tmp: str | os.PathLike, path: str | os.PathLike) -> None:
    """Rename the finished temporary file ``tmp`` onto ``path``, with the permissions a plain
    ``open(path, "w")`` would give (``mkstemp`` makes files private: 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    os.replace(tmp, path)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename,
    so a reader never sees a half-written file; a refused write is a :class:`WriteError`."""
    path = Path(path)
    with writing(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            publish(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode())


#: the folders this process holds the lock of, and the lock files' descriptors
_HELD: dict[Path, int] = {}


@contextmanager
def folder_lock(folder: str | os.PathLike, what: str) -> Iterator[None]:
    """Hold ``folder``'s advisory lock (``flock`` on ``folder/.coe-mj.lock``) while writing it: a second
    writer, in another process, is refused with a :class:`ConfigError` naming the folder and the process
    that holds it, before it writes anything. The kernel releases the lock when its process ends, killed
    or not, so no stale lock is ever left. Re-entrant within a process (a comparison's run holds its run
    folder while the trainer inside it takes the same lock)."""
    try:
        folder = Path(folder).resolve()
    except (RuntimeError, OSError) as e:  # a symlink loop on the way (RuntimeError before Python 3.13)
        raise ConfigError(f"cannot make the folder {str(folder)!r}: {e}") from None
    if folder in _HELD:
        yield
        return
    with writing(folder / LOCK):
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(folder / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 300, 0).decode(errors="replace").strip() or "another process"
        os.close(fd)
        raise ConfigError(f"{str(folder)!r} is being written by {holder}; wait for it to end (or end it), "
                          f"or choose another --out") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"process {os.getpid()} ({what})".encode(), 0)
    _HELD[folder] = fd
    try:
        yield
    finally:
        del _HELD[folder]
        os.close(fd)


def clear_folder(folder: str | os.PathLike) -> None:
    """Remove everything in ``folder`` but its lock file (a run that starts again, under its lock)."""
    import shutil

    for p in Path(folder).iterdir():
        if p.name == LOCK:
            continue
        shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()


def git_revision() -> str | None:
    """The current git commit of this checkout, with ``-dirty`` if it has uncommitted changes to what
    makes results: anything but ``results/`` and ``docs/`` (a summary written into a committed results
    folder, or a regenerated page, changes no code)."""
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!results", ":!docs"],
            cwd=ROOT, capture_output=True, text=True, check=True,
        ).stdout.strip()
        return rev + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return None


def cpu_model() -> str | None:
    """The CPU's model name (/proc/cpuinfo), or None where it cannot be read. A run repeats bit for bit
    on the same CPU; another CPU model (its vector units: oneDNN/MKL pick kernels by them) rounds the
    matrix products differently, and the runs part after the first updates (docs/protocol.md)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def short_revision(rev: str | None) -> str:
    """A recorded git revision for a page: its first 7 characters, keeping ``-dirty`` where the tree had
    uncommitted changes (that commit alone does not reproduce it); ``—`` where none was recorded."""
    if not rev:
        return "—"
    return rev[:7] + ("-dirty" if rev.endswith("-dirty") else "")


def dirty_new_results(root: Path | None = None) -> list[str]:
    """The result files under ``root/results`` (default: this repository's) that git sees as new or
    changed and that record a dirty revision: results are made on a clean tree, so that their commit
    reproduces them."""
    root = root or ROOT
    try:
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all", "results"],
                                cwd=root, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: nothing is new
        return []
    found = []
    for line in status.splitlines():
        path = line[3:].split(" -> ")[-1].strip('"')
        if line[:2].strip() == "D" or not path.endswith(".json"):
            continue
        try:
            rev = json.loads((root / path).read_text()).get("git_revision")
        except (OSError, ValueError, AttributeError):
            continue
        if isinstance(rev, str) and rev.endswith("-dirty"):
            found.append(path)
    return found


def machine_info() -> dict[str, Any]:
    import torch

    info: dict[str, Any] = {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
    }
    return info


#: the repository this package is checked out in (paths under it are recorded relative to it)
ROOT = Path(__file__).resolve().parent.parent
#: set by a sweep's driver for its Ray workers: the command that made their runs (a worker's own argv is
#: Ray's ``default_worker.py``)
COMMAND_ENV = "COE_MJ_COMMAND"
#: an absolute path in a text: a slash that starts a word (not inside a URL, a relative path or a ratio)
_ABSOLUTE = re.compile(r"(?<![\w:/.~$<>-])/[\w.+@=-]+(?:/[\w.+@=-]*)*")
#: system folders a recorded path may name as they are (the same on every machine)
_SYSTEM = ("/usr/", "/bin/", "/etc/", "/dev/", "/proc/", "/opt/", "/lib/", "/sys/")


def command_line() -> str:
    """This process's command line as a user would type it (``coe-mj …`` for ``python -m coe_mj.cli``),
    paths under the repository relative to it; in a sweep's worker, the sweep's command."""
    if os.environ.get(COMMAND_ENV):
        return os.environ[COMMAND_ENV]
    name = Path(sys.argv[0]).name
    if name == "cli.py" and Path(sys.argv[0]).parent.name == "coe_mj":  # python -m coe_mj.cli
        name = "coe-mj"
    return relative_to_repository(" ".join([name, *sys.argv[1:]]))


def relative_to_repository(text: str, root: Path = ROOT) -> str:
    """``text`` with every absolute path under ``root`` written relative to it: the git revision then
    says everything the path did. Other paths are left as they are."""
    base = str(root).rstrip("/")
    if not base:
        return text
    return re.sub(re.escape(base) + r"(?![\w.+@=-])/?", lambda m: "" if m.group(0).endswith("/") else ".",
                  text)


def portable(text: str, root: Path = ROOT) -> str:
    """``text`` (a recorded command, a page) with no absolute path of the machine that made it, for the
    committed results and the docs: paths under the repository are made relative to it, a results or
    runs folder of another checkout becomes ``results/…``, the temporary folder ``$TMPDIR`` and the home
    folder ``~``; any other path keeps its last two parts after ``.../``. System folders stay."""
    text = relative_to_repository(text, root)
    tmp, home = tempfile.gettempdir().rstrip("/"), str(Path.home()).rstrip("/")

    def one(m: re.Match) -> str:
        path = m.group(0)
        if path.startswith(_SYSTEM) or path == "/":
            return path
        for folder in ("/results/", "/runs/"):
            if folder in path:
                return path[path.index(folder) + 1:]
        for base, name in ((tmp, "$TMPDIR"), ("/tmp", "$TMPDIR"), (home, "~")):
            if base not in ("", "/") and (path == base or path.startswith(base + "/")):
                return name + path[len(base):]
        parts = [q for q in path.split("/") if q]
        return ".../" + "/".join(parts[-2:]) if len(parts) > 1 else path

    return _ABSOLUTE.sub(one, text)


def provenance() -> dict[str, Any]:
    """What made an artifact: the command line (:func:`command_line`), git revision and machine."""
    return {
        "command": command_line(),
        "git_revision": git_revision(),
        "machine": machine_info(),
    }


def available_memory() -> int:
    """Bytes this process can still allocate: MemAvailable of /proc/meminfo, else physical memory."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
