"""MAVLink 2 signing keys as MAVProxy users know them."""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

from mavmission.errors import InputError

__all__ = ["load_signing_key"]


def load_signing_key(path: str | os.PathLike[str]) -> bytes:
    """Read a 32-byte key: 64 hex digits, or a passphrase hashed with SHA-256.

    The passphrase rule is MAVProxy's ``signing setup PASSPHRASE``, so a key set up there
    works here. Ground station and fake autopilot share this one reader.
    """
    try:
        text = Path(path).read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"signing key file {os.fspath(path)}: cannot read it ({exc})") from exc
    if not text:
        raise InputError(
            f"signing key file {os.fspath(path)}: empty; expected 64 hex digits or a passphrase"
        )
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()
