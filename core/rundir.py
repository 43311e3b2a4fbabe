"""Output folders of runs: what may be replaced, the lock, staging and publishing.

A run writes into a staging folder ``.NAME.partial-PID`` beside its output and, when it
has finished, puts it in place of the output in one step (an atomic exchange where the
kernel offers one). Only a folder that holds a run of hjvision (the marker file
:data:`MARKER`, written last by every run) or an empty folder may be replaced; anything
else is refused, ``force`` or not, so a mistyped ``-o`` never deletes a user's files.

While a run writes, it holds an exclusive lock on ``.NAME.lock`` beside the output: a
second run into the same output is refused instead of silently replacing the first.
Under the lock no other run writes to this output, so staging folders left by killed
runs are removed, and a previous run left aside by a run killed while publishing
(``.NAME.old-PID`` with no output) is put back.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import os
import shutil
import signal
import threading
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path

from hjvision.errors import InputError

MARKER = ".hjvision-run"
# Folders of the kernel's pseudo file systems: never an output.
_SYSTEM = ("/proc", "/sys", "/dev")


def check_output_path(out: Path, inputs: Iterable[Path] = ()) -> Path:
    """:func:`_check_output_path`; an OSError while looking is an InputError too."""
    try:
        return _check_output_path(out, inputs)
    except OSError as exc:
        raise InputError(f"output {os.fspath(out)!r} cannot be used: {exc.strerror}",
                         hint="write elsewhere with -o") from None


def _check_output_path(out: Path, inputs: Iterable[Path] = ()) -> Path:
    """Refuse an output path that cannot hold a run, before anything is computed.

    Checks the text (NUL bytes, over-long names), where it points (pseudo file systems,
    a dangling symbolic link, a path under a file, an input folder) and that its first
    existing ancestor is a writable folder. Returns the absolute path.
    """
    text = os.fspath(out)
    if "\x00" in text:
        raise InputError(f"output path {text!r} contains a NUL byte")
    if not text.strip():
        raise InputError("the output path is empty", hint="give a folder, e.g. -o runs/mine")
    absolute = Path(os.path.abspath(os.path.expanduser(text)))
    for part in absolute.parts:
        if len(os.fsencode(part)) > _name_max(absolute):
            raise InputError(f"output path {text!r}: the name {part[:40]!r}... is longer than "
                             f"the file system allows ({_name_max(absolute)} bytes)")
    if absolute.is_symlink() and not absolute.exists():
        raise InputError(f"output {text!r} is a symbolic link to nothing",
                         hint="remove the link or write elsewhere with -o")
    real = Path(os.path.realpath(absolute))
    if any(real == Path(s) or Path(s) in real.parents for s in _SYSTEM):
        raise InputError(f"output {text!r} is in a system folder ({real})",
                         hint="write the run to an ordinary folder, e.g. -o runs/mine")
    if absolute.exists() and not absolute.is_dir():
        raise InputError(f"output {text!r} is a file, not a folder",
                         hint="write elsewhere with -o")
    ancestor = real.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"output {text!r} is under {str(ancestor)!r}, which is a file",
                         hint="write elsewhere with -o")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(f"output {text!r}: the folder {str(ancestor)!r} is not writable",
                         hint="write elsewhere with -o")
    for source in inputs:
        src = Path(os.path.realpath(os.path.expanduser(os.fspath(source))))
        if real == src or src in real.parents or real in src.parents:
            raise InputError(f"output {text!r} overlaps the input folder {str(source)!r}",
                             hint="write the run outside the data folder, e.g. -o runs/mine")
    return absolute


def _name_max(path: Path) -> int:
    probe = path
    while not os.path.lexists(probe) and probe != probe.parent:
        probe = probe.parent
    try:
        return os.pathconf(probe, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def is_run(folder: Path) -> bool:
    """Whether ``folder`` holds a run of hjvision (its marker file)."""
    return (folder / MARKER).is_file()


def check_replaceable(out: Path, force: bool) -> None:
    """Refuse an existing output unless it is empty or (with ``force``) one of our runs."""
    if not out.exists():
        return
    if not out.is_dir():
        raise InputError(f"output {str(out)!r} is a file, not a folder",
                         hint="write elsewhere with -o")
    if not any(out.iterdir()):
        return
    if not is_run(out):
        raise InputError(f"output folder {str(out)!r} holds files that are not a run of "
                         f"hjvision; they are never replaced, --force or not",
                         hint="write elsewhere with -o (a new or empty folder)")
    if not force:
        raise InputError(f"output folder {str(out)!r} already holds a run",
                         hint="pass --force to replace it, or -o to write elsewhere")


def write_marker(folder: Path, config_hash: str) -> None:
    from hjvision import __version__
    from hjvision import io as hio

    hio.atomic_write(folder / MARKER, (json.dumps(
        {"config_hash": config_hash, "hjvision_version": __version__}) + "\n").encode())


# ------------------------------------------------------------------ lock and staging


def _lock_path(out: Path) -> Path:
    return out.parent / f".{out.name}.lock"


@contextlib.contextmanager
def output_lock(out: Path) -> Iterator[None]:
    """Hold the exclusive lock of ``out`` for the block; InputError if another run has it.

    The lock file is removed on release. A run that opened the file just before it was
    removed would lock a file nobody else sees, so the lock is only taken when the path
    still names the locked file.
    """
    path = _lock_path(out)
    for _ in range(10):
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES):
                raise InputError(f"another run is writing to {str(out)!r}",
                                 hint="wait for it to finish, or write elsewhere with "
                                      "-o") from None
            raise
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    else:
        raise InputError(f"cannot take the lock of {str(out)!r}: it keeps changing")
    try:
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)


def staging_path(out: Path) -> Path:
    return out.parent / f".{out.name}.partial-{os.getpid()}"


def clean_stale(out: Path) -> list[Path]:
    """Under the lock of ``out``: remove staging of killed runs, restore a run left aside.

    Returns what was removed or restored.
    """
    done = []
    parent = out.parent
    if not parent.is_dir():
        return done
    olds = sorted(parent.glob(f".{out.name}.old-*"))
    if olds and not out.exists() and is_run(olds[-1]):
        olds[-1].rename(out)
        done.append(olds.pop())
    for stale in [*parent.glob(f".{out.name}.partial-*"), *olds]:
        shutil.rmtree(stale, ignore_errors=True)
        done.append(stale)
    return done


_STOPPING = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held back while the block runs (in the main thread): putting
    a finished run in place is never cut in the middle, and a signal that came during
    it is dropped with a warning, since the run is then complete. Their handlers are
    swapped for one that notes the signal (a thread's signal mask would not do: the
    process's other threads still take the signal, and Python runs its handler in the
    main thread). In another thread the block runs unguarded."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []
    previous = {s: signal.signal(s, lambda signum, frame: came.append(signum))
                for s in _STOPPING}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        if came:
            names = ", ".join(dict.fromkeys(signal.Signals(s).name for s in came))
            warnings.warn(f"{names} came while the finished run was put in place: the "
                          f"run is complete", RuntimeWarning, stacklevel=3)


def publish(staging: Path, out: Path) -> None:
    """Put ``staging`` in place of ``out`` (atomically exchanged where possible)."""
    if out.exists() and _exchange(staging, out):
        shutil.rmtree(staging, ignore_errors=True)
        return
    old = None
    if out.exists():
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        out.rename(old)
    staging.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step with Linux's renameat2(RENAME_EXCHANGE)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    result = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b),
                       _RENAME_EXCHANGE)
    return result == 0
