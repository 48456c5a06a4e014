"""Record ids, timestamps and list cursors."""

from __future__ import annotations

import base64
import binascii
import json
import re
import secrets
from datetime import UTC, datetime

RECORD_ID = re.compile(r"^[a-z]{2}_[0-9a-f]{24}$")
"""Every id ``new_id`` makes (what a cursor may name)."""


def new_id(prefix: str) -> str:
    """``prefix`` + '_' + 24 random hex digits (96 bits), e.g. ``pl_3f2a...``."""
    return f"{prefix}_{secrets.token_hex(12)}"


def utcnow() -> datetime:
    return datetime.now(UTC)


def iso(value: datetime) -> str:
    """ISO 8601 in UTC with microseconds and a 'Z'."""
    return value.astimezone(UTC).isoformat(timespec="microseconds").replace("+00:00", "Z")


def encode_cursor(created_at: datetime, record_id: str) -> str:
    """An opaque cursor pointing just past (``created_at``, ``record_id``)."""
    raw = json.dumps([iso(created_at), record_id], separators=(",", ":")).encode()
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


def decode_cursor(cursor: str) -> tuple[datetime, str]:
    """The position a cursor names; ValueError if it is not one this service made (not
    base64 JSON of [ISO time with offset, record id], or a time out of range)."""
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4))
        when, record_id = json.loads(raw)
        if not isinstance(when, str) or not isinstance(record_id, str):
            raise TypeError("not [time, id]")
        created_at = datetime.fromisoformat(when.replace("Z", "+00:00"))
        if created_at.tzinfo is not None:
            created_at = created_at.astimezone(UTC)  # OverflowError out of range
    except (binascii.Error, ValueError, TypeError, UnicodeDecodeError, OverflowError) as exc:
        raise ValueError("not a cursor returned by this list") from exc
    if created_at.tzinfo is None or not RECORD_ID.fullmatch(record_id):
        raise ValueError("not a cursor returned by this list")
    return created_at, record_id
