"""Opening input files safely: regular files only, never blocking, optionally not through a link.

``open()`` on a FIFO blocks until a writer appears, which for a FIFO named ``sprite.png`` in
an input folder is for ever; on a character device it may read without end. Every reader
of an untrusted path opens it with :func:`open_regular`: ``O_NONBLOCK`` so that the open itself
cannot block, then ``fstat`` on the open descriptor (no race between the check and the read)
to refuse anything that is not a regular file, then blocking reads as usual.
"""

from __future__ import annotations

import errno
import fcntl
import os
import stat


class NotRegularFile(OSError):
    """The path is a folder, FIFO, socket or device (or, with ``follow_links=False``, a link)."""


def describe_mode(mode: int) -> str:
    """``'a folder'``, ``'a FIFO'``, ... for an ``st_mode`` that is not a regular file's."""
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISLNK, "a symbolic link")):
        if test(mode):
            return name
    return "not a regular file"


def open_regular(path, *, follow_links: bool = True):
    """Open ``path`` for binary reading if it is a regular file; a file object.

    Parameters
    ----------
    path : path-like
    follow_links : bool
        False refuses a symbolic link as the last component (``O_NOFOLLOW``): files inside an
        export folder must not lead out of it.

    Raises
    ------
    NotRegularFile
        ``path`` is not a regular file (``strerror`` says what it is).
    OSError
        It cannot be opened (``FileNotFoundError``, ``PermissionError``, ...).
    """
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    if not follow_links:
        flags |= getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if exc.errno == errno.ELOOP and not follow_links:
            raise NotRegularFile(errno.ELOOP, "a symbolic link (not followed here)", str(path)) from None
        if exc.errno in (errno.ENXIO, errno.EOPNOTSUPP):  # a socket, or a FIFO opened without a reader
            raise NotRegularFile(exc.errno, "not a regular file", str(path)) from None
        raise
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise NotRegularFile(errno.EINVAL, describe_mode(mode) + ", not a regular file", str(path))
        fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~os.O_NONBLOCK)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular(path, limit: int, *, follow_links: bool = True) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    Raises
    ------
    NotRegularFile, OSError
        As :func:`open_regular`.
    FileTooLarge
        The file holds more than ``limit`` bytes (checked from ``fstat`` before reading, and
        again while reading: it may grow).
    """
    with open_regular(path, follow_links=follow_links) as f:
        size = os.fstat(f.fileno()).st_size
        if size > limit:
            raise FileTooLarge(errno.EFBIG, f"file of {size} bytes exceeds the limit of {limit}", str(path))
        data = f.read(size + 1)  # not limit + 1: read() allocates what it is asked for
        if len(data) > size:  # it grew since fstat
            data += f.read(limit + 1 - len(data))
    if len(data) > limit:
        raise FileTooLarge(errno.EFBIG, f"file exceeds the limit of {limit} bytes", str(path))
    return data


class FileTooLarge(OSError):
    """A file is larger than the reader's limit."""


def reason(exc: OSError) -> str:
    """The part of an OSError worth printing after a file's name: ``'no such file'``, ``'a FIFO ...'``."""
    if isinstance(exc, FileNotFoundError):
        return "no such file"
    if isinstance(exc, IsADirectoryError):
        return "a folder, not a file"
    return exc.strerror or str(exc)


def is_regular(path) -> bool:
    """Is ``path`` a regular file (links followed)? Never raises, never blocks."""
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except (OSError, ValueError):
        return False

