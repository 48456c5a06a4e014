"""``loopbend db`` and ``loopbend keys``: database migrations and per-client API keys."""

from __future__ import annotations

import argparse
import sys


def open_storage():
    from app.settings import get_settings
    from app.storage import Storage

    storage = Storage.from_settings(get_settings())
    storage.upgrade()
    return storage


def cmd_db(args: argparse.Namespace) -> int:
    from app.db import migrate
    from app.settings import get_settings
    from app.storage import Storage

    if args.action in ("check", "backup"):
        from app.db import admin

        return admin.command(args.action, args.path, get_settings())
    storage = Storage.from_settings(get_settings())
    if args.action == "upgrade":
        revision = storage.upgrade()
        print(f"database {storage.description} is at revision {revision} (newest)")
    else:
        current = migrate.current_revision(storage.engine)
        head = migrate.head_revision()
        state = "newest" if current == head else f"newest is {head}: run loopbend db upgrade"
        print(f"database {storage.description} is at revision {current} ({state})")
    storage.close()
    return 0


def cmd_keys(args: argparse.Namespace) -> int:
    import secrets

    from sqlalchemy.exc import IntegrityError

    from app.db import keys as db_keys
    from app.security import key_sha256
    from app.settings import CLIENT_NAME

    if args.action in ("add", "remove") and not args.name:
        print(
            f"error: loopbend keys {args.action} NAME: the client's name is missing",
            file=sys.stderr,
        )
        return 2
    storage = open_storage()
    try:
        if args.action == "add":
            if not CLIENT_NAME.fullmatch(args.name):
                print("error: NAME must be 1 to 64 of A-Z a-z 0-9 . _ -", file=sys.stderr)
                return 2
            key = secrets.token_urlsafe(32)
            try:
                storage.run(db_keys.add, args.name, key_sha256(key))
            except IntegrityError:
                print(
                    f"error: client {args.name!r} already has a key; "
                    f"`loopbend keys remove {args.name}` first",
                    file=sys.stderr,
                )
                return 2
            print(key)
            print(
                f"(shown once) the key of client {args.name!r}; only its SHA-256 is stored, "
                f"in the api_keys table of {storage.description}. A running server "
                "accepts it within 5 s.",
                file=sys.stderr,
            )
        elif args.action == "remove":
            if not storage.run(db_keys.remove, args.name):
                print(f"error: no stored key for client {args.name!r}", file=sys.stderr)
                return 2
            print(f"removed the key of client {args.name!r} from {storage.description}")
        else:
            for name, created in storage.run(db_keys.listing):
                print(f"{name}\t{created.isoformat(timespec='seconds')}")
    finally:
        storage.close()
    return 0


def add_storage_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("db", help="database migrations (run at start too), check, backup")
    p.add_argument(
        "action",
        choices=["upgrade", "current", "check", "backup"],
        help="upgrade: migrate to the newest revision; current: show the revision; check: "
        "revision, integrity and a write (of PATH, an SQLite file, if given); backup PATH: "
        "SQLite online backup to a new file",
    )
    p.add_argument("path", nargs="?", help="check: an SQLite file; backup: the new file")
    p.set_defaults(func=cmd_db)

    p = sub.add_parser("keys", help="per-client API keys stored as SHA-256 in the database")
    p.add_argument("action", choices=["add", "list", "remove"])
    p.add_argument("name", nargs="?", help="client name (add, remove)")
    p.set_defaults(func=cmd_keys)
