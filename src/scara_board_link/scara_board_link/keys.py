"""
The arm's link secret: a key file readable by its owner only.

The file holds the secret as hexadecimal (at least 16 bytes; lines starting with '#' are comments).
Both ends of the link refuse a file that anybody but its owner can read, or that belongs to another
user: the secret is what keeps a stranger on the network from driving the arm.

The default key (``default_key_path()``: ``$VSFUZZY_BOARD_KEY``, else
``$XDG_CONFIG_HOME/vsfuzzy/board.key``, else ``~/.config/vsfuzzy/board.key``) is created,
owner-only, the first time the bridge or the emulator needs it, so the two pair up with no options
on one machine.  A real arm's key is copied to the PC and named with the bridge's ``key_file``
parameter.
"""

from __future__ import annotations

import os
from pathlib import Path
import secrets
import stat

__all__ = [
    'KeyFileError',
    'default_key_path',
    'load_key',
    'create_key',
    'load_or_create_default',
    'resolve_secret',
]

MIN_BYTES = 16


class KeyFileError(Exception):
    """A key file that cannot be used; the message says why and what to do."""


def default_key_path() -> Path:
    env = os.environ.get('VSFUZZY_BOARD_KEY')
    if env:
        return Path(env).expanduser()
    base = os.environ.get('XDG_CONFIG_HOME') or str(Path.home() / '.config')
    return Path(base) / 'vsfuzzy' / 'board.key'


def load_key(path: str | Path) -> bytes:
    path = Path(path).expanduser()
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, 'O_NOFOLLOW', 0))
    except FileNotFoundError:
        raise KeyFileError(f'key file {path} does not exist') from None
    except OSError as exc:
        raise KeyFileError(f'cannot open key file {path}: {exc.strerror}') from None
    with os.fdopen(fd, 'r') as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise KeyFileError(f'key file {path} is not a regular file')
        if st.st_uid != os.getuid():
            raise KeyFileError(
                f'key file {path} belongs to uid {st.st_uid}, not to this user ({os.getuid()})'
            )
        if st.st_mode & 0o077:
            raise KeyFileError(
                f'key file {path} can be read or written by others (mode '
                f'{stat.S_IMODE(st.st_mode):04o}): run chmod 600 {path}'
            )
        text = f.read(4096)
    lines = [
        ln.strip() for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith('#')
    ]
    try:
        key = bytes.fromhex(''.join(lines))
    except ValueError:
        raise KeyFileError(f'key file {path} does not hold a hexadecimal secret') from None
    if len(key) < MIN_BYTES:
        raise KeyFileError(
            f'key file {path} holds {len(key)} bytes; at least {MIN_BYTES} are needed'
        )
    return key


def create_key(path: str | Path) -> bytes:
    """Return a new random 32-byte secret in a new owner-only file (never overwrites one)."""
    path = Path(path).expanduser()
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    key = secrets.token_bytes(32)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, 'w') as f:
        f.write('# vsfuzzy board link secret; keep it owner-only\n' + key.hex() + '\n')
    return key


def load_or_create_default() -> tuple[bytes, Path, bool]:
    """(secret, path, created) of the default key, made on first use."""
    path = default_key_path()
    try:
        return load_key(path), path, False
    except KeyFileError:
        if path.exists():
            raise
    try:
        return create_key(path), path, True
    except FileExistsError:  # the other end created it a moment ago
        return load_key(path), path, False


def resolve_secret(key_file: str, allow_unauthenticated: bool) -> tuple[bytes, str, str]:
    """
    Return (secret, problem, note): the bridge's key decision.

    ``key_file`` or the default key (created when missing).  ``problem`` is '' or why the link is
    not authenticated (then the outputs cannot be enabled); an unusable key with
    ``allow_unauthenticated`` gives an empty secret and no problem.  ``note`` is what to tell the
    user ('' for nothing).
    """
    try:
        if key_file:
            return load_key(key_file), '', ''
        key, path, created = load_or_create_default()
        note = (
            f'created a new default link key {path} (owner-only); the device emulator uses the '
            'same one'
        )
        return key, '', note if created else ''
    except KeyFileError as exc:
        if allow_unauthenticated:
            return b'', '', f'{exc}: running UNAUTHENTICATED (allow_unauthenticated is set)'
        return (
            b'',
            f'{exc}; set key_file, or allow_unauthenticated:=true',
            f'{exc}: the outputs cannot be enabled (fix the key, or set '
            'allow_unauthenticated:=true to run without one)',
        )
