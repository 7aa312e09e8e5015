"""Files that never destroy data: text input read safely, outputs written atomically, and the
all-or-nothing outputs of a command.

- :func:`read_text`: UTF-8 (a UTF-8 BOM is tolerated), bounded in size; binary data, another
  encoding or a directory is an :class:`~bearing_model.errors.InputError` naming the file.
- :func:`atomic_write`: a temporary file beside the target, renamed onto it only when the block
  succeeds; a symlink is followed (the file it names is replaced), anything else that is not a
  regular file (a directory, a device such as ``/dev/full``, a pipe) is never replaced. The file
  gets the permissions of a plain ``open`` (0666 less the umask). An ``OSError`` names the
  user's path, never the temporary one. Temporary files are removed on an exception, on SIGINT
  and on SIGTERM (while a write is open, SIGTERM raises :class:`Terminated`, ``SystemExit(143)``,
  in the main thread unless the program installed its own handler).
- :func:`all_or_nothing`: inside it, every :func:`atomic_write` only writes its temporary file;
  all of them are renamed at the end when the block succeeds, and none when it fails (the
  "wrote PATH" notices are held back until then, directories it created are removed again).
  A signal during the renames undoes them: the outputs are all new or all as they were.
  An output that is one of the block's ``inputs``, or a file written twice, is refused.
- :func:`check_paths`: the options of a command, checked before it computes anything: no output
  is an input or another output (same path after symlinks, or same inode: hard links), no output
  is a non-regular file.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import signal
import stat
import sys
import tempfile
import threading
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from ..errors import InputError

#: largest text table (CSV, AT2) read [bytes]
MAX_TEXT_BYTES = 1 << 30
#: largest description file (JSON, TOML) read [bytes]
MAX_DESCRIPTION_BYTES = 16 << 20
_BOM = b"\xef\xbb\xbf"
_CHUNK = 1 << 20

PathLike = str | os.PathLike[str]


# ------------------------------------------------------------------------------------- reading
def open_input(path: PathLike) -> Any:
    """``path`` opened for reading bytes (the caller closes it); :class:`InputError` naming it
    when it is a directory or missing."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{p}: is a directory, not a file")
    try:
        return open(p, "rb")
    except FileNotFoundError as exc:
        raise InputError(f"file not found: {p}") from exc


def read_bytes(path: PathLike, limit: int = MAX_TEXT_BYTES, *, binary_ok: bool = False) -> bytes:
    """The bytes of ``path``, at most ``limit``. :class:`FileNotFoundError` when it is missing;
    :class:`InputError` naming it when it is a directory, larger than ``limit`` or (unless
    ``binary_ok``) holds a NUL byte (binary data)."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{p}: is a directory, not a file")
    chunks: list[bytes] = []
    size = 0
    with open(p, "rb") as fh:
        while True:
            chunk = fh.read(_CHUNK)
            if not chunk:
                break
            nul = -1 if binary_ok else chunk.find(b"\0")
            if nul >= 0:
                raise InputError(f"{p}: not a text file (binary data: a NUL byte at offset "
                                 f"{size + nul})")
            size += len(chunk)
            if size > limit:
                raise InputError(f"{p}: larger than the {limit} bytes accepted for this file")
            chunks.append(chunk)
    return b"".join(chunks)


def read_text(path: PathLike, limit: int = MAX_TEXT_BYTES) -> str:
    """The text of ``path`` as UTF-8 (a leading UTF-8 BOM dropped), checked by
    :func:`read_bytes`; another encoding is an :class:`InputError` naming the file and offset."""
    data = read_bytes(path, limit)
    if data.startswith(_BOM):
        data = data[len(_BOM):]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{Path(path)}: not a UTF-8 text file (byte 0x{data[exc.start]:02x} "
                         f"at offset {exc.start})") from None


def in_file(exc: InputError, path: PathLike) -> InputError:
    """``exc`` with the file ``path`` named in its message (its field and row kept), unless the
    message names it already."""
    if str(path) in str(exc):
        return exc
    prefix = str(InputError("", field=exc.field, row=exc.row))
    raw = str(exc)[len(prefix):] if str(exc).startswith(prefix) else str(exc)
    out = InputError(f"{path}: {raw}", field=exc.field, row=exc.row)
    return out


# ------------------------------------------------------------------------------------- paths
def _stat(p: PathLike) -> os.stat_result | None:
    try:
        return os.stat(p)
    except (OSError, ValueError):
        return None


def same_file(a: PathLike, b: PathLike) -> bool:
    """Whether ``a`` and ``b`` are one file: the same inode (hard links, symlinks) when both
    exist, else the same absolute path after resolving symlinks."""
    sa, sb = _stat(a), _stat(b)
    if sa is not None and sb is not None:
        return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)
    return os.path.realpath(a) == os.path.realpath(b)


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a pipe"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def output_target(path: PathLike) -> Path:
    """The file an output ``path`` replaces: ``path`` itself, or the file a symlink names.
    :class:`InputError` when it exists and is not a regular file (never replaced), and for a
    symlink that loops or dangles (where a write would land is not what the name says)."""
    p = Path(path)
    try:
        target = Path(os.path.realpath(p, strict=True)) if p.is_symlink() else p
    except FileNotFoundError:
        raise InputError(f"{p}: is a dangling symlink (its target does not exist): refusing to "
                         "write through it") from None
    except OSError:
        raise InputError(f"{p}: is a symlink loop: refusing to write through it") from None
    try:
        os.stat(target)
    except FileNotFoundError:
        pass
    except OSError as exc:  # a loop in a directory of the path, a name too long...
        raise InputError(f"{p}: cannot be written ({exc.strerror})") from None
    st = _stat(target)
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise InputError(f"{p}: is {_kind(st.st_mode)}, not a regular file: refusing to "
                         "replace it")
    if st is None:
        q = target.parent
        while not os.path.lexists(q) and q != q.parent:
            q = q.parent
        if os.path.lexists(q) and not q.is_dir():
            raise InputError(f"{p}: {q} is not a directory")
    return target


def check_paths(
    inputs: Mapping[str, PathLike | None],
    outputs: Mapping[str, PathLike | None],
    out_dirs: Mapping[str, tuple[PathLike | None, Iterable[str] | None]] | None = None,
) -> None:
    """Refuse, before a command computes anything, outputs that would destroy data.

    ``inputs``/``outputs`` map the option (``--history``) to its path (None: not given; an
    input that is no file, e.g. a preset name, is ignored). ``out_dirs`` maps an output
    directory option to ``(directory, names of the files it writes there or None)``. Raises
    :class:`InputError` naming the option: an output that is not a regular file, that is an
    input (same path or same inode), or that another output also names.
    """
    ins = {k: v for k, v in inputs.items() if v is not None and os.path.lexists(v)}
    seen: dict[str, PathLike] = {}
    for label, path in outputs.items():
        if path is None:
            continue
        try:
            output_target(path)
        except InputError as exc:
            raise InputError(str(exc), field=label) from None
        for ilabel, ipath in ins.items():
            if same_file(path, ipath):
                raise InputError(f"{path} is the input {ilabel}: refusing to overwrite an input",
                                 field=label)
        for olabel, opath in seen.items():
            if same_file(path, opath):
                raise InputError(f"{path} is also the output {olabel}", field=label)
        seen[label] = path
    for label, (d, names) in (out_dirs or {}).items():
        if d is None:
            continue
        st = _stat(d)
        if st is not None and not stat.S_ISDIR(st.st_mode):
            raise InputError(f"{d}: is not a directory", field=label)
        for ilabel, ipath in ins.items():
            if same_file(d, ipath):
                raise InputError(f"{d} is the input {ilabel}: refusing to write into an input",
                                 field=label)
        listed = list(names) if names is not None else None
        for olabel, opath in [*ins.items(), *seen.items()]:
            parent = os.path.dirname(os.path.realpath(opath))
            if parent == os.path.realpath(d) and (listed is None
                                                  or os.path.basename(opath) in listed):
                kind = "input" if olabel in ins else "output"
                raise InputError(f"{d} would overwrite the {kind} {olabel} ({opath})",
                                 field=label)


# ------------------------------------------------------------------- temporary files, signals
_LIVE: set[str] = set()
_LOCK = threading.Lock()
_SIGNALS: dict[int, Any] = {}
_DEPTH = 0


class Terminated(SystemExit):
    """SIGTERM or SIGHUP inside :func:`cleanup_on_signals`: ``code`` is 128 + the signal's
    number (143, 129), the exit status of a command ended by it."""


#: the signals that reached a handler of :func:`cleanup_on_signals` during the current command:
#: a library that catches every exception (a bare ``except:``, ``PyErr_Clear`` in C) can swallow
#: the KeyboardInterrupt or Terminated raised, never this record (:func:`signal_arrived`)
_ARRIVED: list[int] = []


def _terminate(signum: int, _frame: Any) -> None:
    _ARRIVED.append(signum)
    raise Terminated(128 + signum)


def _interrupt(signum: int, _frame: Any) -> None:
    _ARRIVED.append(signum)
    raise KeyboardInterrupt


def _unraisable(arg: Any) -> None:
    """``sys.unraisablehook`` inside :func:`cleanup_on_signals`: a signal's own exception raised
    where Python cannot pass it on (a weakref callback such as the import system's module-lock
    cleanup, a ``__del__``) is not printed ("Exception ignored in ..."): it is noted and raised
    again at the next :func:`signal_arrived`. Anything else goes to the previous hook."""
    if _ARRIVED and isinstance(arg.exc_value, (KeyboardInterrupt, Terminated)):
        return
    (_HOOK[0] if _HOOK else sys.__unraisablehook__)(arg)


#: the unraisable hook :func:`cleanup_on_signals` replaced
_HOOK: list[Any] = []


def signal_arrived() -> None:
    """Raise again the first signal that arrived inside :func:`cleanup_on_signals` (SIGINT:
    KeyboardInterrupt; SIGTERM, SIGHUP: :class:`Terminated`), if one did: for the places that
    must not go on as if it had not (a commit of outputs, the end of a command), even when
    something in between swallowed the exception it raised."""
    if _ARRIVED:
        sig = _ARRIVED[0]
        if sig == signal.SIGINT:
            raise KeyboardInterrupt
        raise Terminated(128 + sig)


#: the signals held back while a commit renames its files
_DEFERRED = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


@contextlib.contextmanager
def _signals_deferred() -> Iterator[Any]:
    """Hold SIGINT, SIGTERM and SIGHUP back while inside (main thread): their handlers only note
    them; yields a function telling whether one arrived. On leaving, the program's handlers are
    back and each noted signal is raised again (KeyboardInterrupt, :class:`Terminated`, or the
    default action). A signal the program ignores is not noted."""
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    got: list[int] = []
    old: dict[int, Any] = {}
    for sig in _DEFERRED:
        with contextlib.suppress(ValueError, OSError, TypeError):
            prev = signal.getsignal(sig)
            if prev is signal.SIG_IGN or prev is None:
                continue
            old[sig] = signal.signal(sig, lambda signum, _frame: got.append(signum))
    try:
        yield lambda: bool(got)
    finally:
        for sig, prev in old.items():
            signal.signal(sig, prev)
        for sig in dict.fromkeys(got):
            signal.raise_signal(sig)


def _remove_live() -> None:
    for tmp in list(_LIVE):
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    _LIVE.clear()


import atexit as _atexit  # noqa: E402 - beside its only use

_atexit.register(_remove_live)


@contextlib.contextmanager
def cleanup_on_signals() -> Iterator[None]:
    """While inside, SIGTERM (and SIGHUP) raise :class:`Terminated` (a ``SystemExit`` of status
    143, 129) in the main thread, so that the ``finally`` blocks remove temporary files; SIGINT
    raises KeyboardInterrupt as Python's default handler does. Each of them is also noted, for
    :func:`signal_arrived`, also when it was raised where Python cannot pass it on (then it is
    not printed either: :func:`_unraisable`). A handler the program installed is kept (an
    ignored SIGINT stays ignored). ``vfs`` runs every command inside it."""
    global _DEPTH
    main = threading.current_thread() is threading.main_thread()
    if main:
        with _LOCK:
            if _DEPTH == 0:
                _ARRIVED.clear()
                _HOOK[:] = [sys.unraisablehook]
                sys.unraisablehook = _unraisable
                # SIGTERM's last: once it is caught (what a test reads in /proc), all are
                for name, default, handler in (("SIGINT", signal.default_int_handler,
                                                _interrupt),
                                               ("SIGHUP", signal.SIG_DFL, _terminate),
                                               ("SIGTERM", signal.SIG_DFL, _terminate)):
                    sig = getattr(signal, name, None)
                    if sig is None:
                        continue
                    with contextlib.suppress(ValueError, OSError):
                        if signal.getsignal(sig) is default:
                            _SIGNALS[sig] = signal.signal(sig, handler)
            _DEPTH += 1
    try:
        yield
    finally:
        if main:
            with _LOCK:
                _DEPTH -= 1
                if _DEPTH == 0:
                    for sig, old in _SIGNALS.items():
                        with contextlib.suppress(ValueError, OSError):
                            signal.signal(sig, old)
                    _SIGNALS.clear()
                    if _HOOK:
                        sys.unraisablehook = _HOOK.pop()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _user_error(exc: OSError, path: PathLike) -> OSError:
    """``exc`` reported under the user's ``path`` (not the temporary file's name)."""
    err = OSError(exc.errno, exc.strerror or str(exc), str(path))
    return err


def _mkdirs(d: Path) -> list[Path]:
    """Create ``d`` and its missing parents; the directories created, deepest first."""
    made: list[Path] = []
    q = d
    while not q.exists() and q != q.parent:
        made.append(q)
        q = q.parent
    d.mkdir(parents=True, exist_ok=True)
    return made


def _rmdirs(made: Iterable[Path]) -> None:
    for d in sorted(set(made), key=lambda q: len(q.parts), reverse=True):
        with contextlib.suppress(OSError):
            d.rmdir()


# ------------------------------------------------------------------------ all-or-nothing
@dataclass
class _Stage:
    inputs: dict[str, str] = field(default_factory=dict)
    pending: list[tuple[str, Path, str]] = field(default_factory=list)  # tmp, target, user path
    notices: list[str] = field(default_factory=list)
    made: list[Path] = field(default_factory=list)


_STAGE: contextvars.ContextVar[_Stage | None] = contextvars.ContextVar("vfs_stage", default=None)


def staged_notice(line: str) -> bool:
    """Hold back a "wrote" line until :func:`all_or_nothing` commits; False outside one."""
    st = _STAGE.get()
    if st is None:
        return False
    st.notices.append(line)
    return True


@contextlib.contextmanager
def all_or_nothing(inputs: Mapping[str, PathLike | None] | None = None) -> Iterator[None]:
    """Every :func:`atomic_write` inside writes its temporary file only; on success all are
    renamed onto their targets (then the held-back "wrote" notices are printed), on any
    exception none is and the temporary files and created directories are removed. A write to
    one of ``inputs`` (option -> path) or to a file already written in the block is refused."""
    if _STAGE.get() is not None:  # nested: the outer block commits
        yield
        return
    st = _Stage(inputs={k: os.fspath(v) for k, v in (inputs or {}).items()
                        if v is not None and os.path.lexists(v)})
    token = _STAGE.set(st)
    ok = False
    try:
        with cleanup_on_signals():
            try:
                yield
                # a signal whose exception something swallowed: no commit
                signal_arrived()
                ok = True
            finally:
                _STAGE.reset(token)
                if ok:
                    _commit(st)
                else:
                    _discard(st)
    finally:
        _discard(st)  # what a signal between the block's end and the commit left pending
        if not ok:
            _rmdirs(st.made)
    for line in st.notices:
        print(line, file=sys.stderr, flush=True)


def _discard(st: _Stage) -> None:
    for tmp, _, _ in st.pending:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        _LIVE.discard(tmp)
    st.pending.clear()


def _commit(st: _Stage) -> None:
    """Rename every pending file onto its target; when one rename fails, the targets already
    replaced get their old content back (hard-linked beforehand) and nothing remains. SIGINT,
    SIGTERM and SIGHUP are held back meanwhile: one that arrives during the renames undoes them
    too (every output as it was), and is then delivered (KeyboardInterrupt, Terminated)."""
    backups: list[tuple[Path, str | None]] = []

    def undo() -> None:
        for target, backup in reversed(backups):
            with contextlib.suppress(OSError):
                if backup:
                    os.replace(backup, target)
                    _LIVE.discard(backup)
                else:
                    os.unlink(target)
        _discard(st)
        _rmdirs(st.made)

    signalled = False
    with _signals_deferred() as arrived:
        try:
            for tmp, target, user in st.pending:
                output_target(user)  # not replaced by something else meanwhile
                backup = None
                if target.exists():
                    backup = f"{tmp}.old"
                    try:
                        os.link(target, backup)
                        _LIVE.add(backup)
                    except OSError:
                        backup = None
                # listed before the rename: an interrupt raised just after it still undoes it
                backups.append((target, backup))
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    backups.pop()
                    if backup:
                        os.unlink(backup)
                        _LIVE.discard(backup)
                    raise _user_error(exc, user) from None
                _LIVE.discard(tmp)
            signalled = arrived()
        except BaseException:
            undo()
            raise
        if signalled:
            undo()
        else:
            for _, backup in backups:
                if backup:
                    with contextlib.suppress(OSError):
                        os.unlink(backup)
                    _LIVE.discard(backup)
            st.pending.clear()
    if signalled:  # raised again on leaving the block above; here if its handler returned
        raise KeyboardInterrupt


@contextlib.contextmanager
def command_outputs(
    inputs: Mapping[str, PathLike | None],
    outputs: Mapping[str, PathLike | None],
    out_dirs: Mapping[str, tuple[PathLike | None, Iterable[str] | None]] | None = None,
) -> Iterator[None]:
    """The outputs of one command: :func:`check_paths` now, then :func:`all_or_nothing` with
    ``inputs`` around the block (option -> path, as for :func:`check_paths`)."""
    check_paths(inputs, outputs, out_dirs)
    with all_or_nothing(inputs):
        yield


# ------------------------------------------------------------------------------ writing
@contextlib.contextmanager
def atomic_write(path: PathLike, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; rename it onto ``path`` only if the block succeeds
    (inside :func:`all_or_nothing`: when that block succeeds). See the module docstring."""
    target = output_target(path)
    st = _STAGE.get()
    if st is not None:
        for label, ipath in st.inputs.items():
            if same_file(target, ipath):
                raise InputError(f"{path} is the input {label}: refusing to overwrite an input")
        for _, other, user in st.pending:
            if same_file(target, other):
                raise InputError(f"{path}: written twice by this command (also as {user})")
    made: list[Path] = []
    fd, tmp = -1, ""
    try:
        # signals held back from the file's creation to its record in _LIVE: one arriving in
        # between (inside mkstemp, after its open) would leave a file nobody knows of
        with _signals_deferred():
            made = _mkdirs(target.parent)
            fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                       dir=target.parent)
            _LIVE.add(tmp)
    except BaseException as exc:  # the OSError of the creation, or the signal held back
        if tmp:
            with contextlib.suppress(OSError):
                os.close(fd)
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            _LIVE.discard(tmp)
        _rmdirs(made)
        if isinstance(exc, OSError):
            raise _user_error(exc, path) from None
        raise
    ok = False
    try:
        with cleanup_on_signals():
            try:
                with os.fdopen(fd, mode) as fh:
                    yield fh
            except OSError as exc:
                if exc.filename is None:  # a failed write or close: name the user's file
                    raise _user_error(exc, path) from exc
                raise
            with contextlib.suppress(OSError):
                os.chmod(tmp, 0o666 & ~_umask())
            if st is not None:
                st.pending.append((tmp, target, os.fspath(path)))
                st.made.extend(made)
            else:
                signal_arrived()  # one whose exception was swallowed: not renamed
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    raise _user_error(exc, path) from None
                _LIVE.discard(tmp)
            ok = True
    finally:
        if not ok:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            _LIVE.discard(tmp)
            _rmdirs(made)


__all__ = ["MAX_DESCRIPTION_BYTES", "MAX_TEXT_BYTES", "all_or_nothing", "atomic_write",
           "check_paths", "cleanup_on_signals", "command_outputs", "in_file", "output_target",
           "read_bytes", "read_text", "same_file", "signal_arrived", "staged_notice"]
