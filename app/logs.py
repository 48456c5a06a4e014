"""Structured logging: one JSON object per line on stderr, stamped with the request id."""

from __future__ import annotations

import json
import logging
import sys
from contextvars import ContextVar
from datetime import UTC, datetime
from typing import Any

request_id_var: ContextVar[str | None] = ContextVar("loopbend_request_id", default=None)
_HANDLER_MARK = "_loopbend_json_handler"


class JsonFormatter(logging.Formatter):
    """One JSON object per line: ts, level, logger, message, request_id and extras."""

    _FIELDS = ("request_id", "method", "route", "path", "status", "duration_ms", "client")

    def format(self, record: logging.LogRecord) -> str:
        entry: dict[str, Any] = {
            "ts": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
        }
        for name in self._FIELDS:
            value = getattr(record, name, None)
            if value is not None:
                entry[name] = value
        if "request_id" not in entry and (rid := request_id_var.get()) is not None:
            entry["request_id"] = rid
        if record.exc_info:
            entry["exception"] = self.formatException(record.exc_info)
        return json.dumps(entry, default=str)


class RequestIdFilter(logging.Filter):
    """Stamp each record with the current request's id while it is being logged."""

    def filter(self, record: logging.LogRecord) -> bool:
        if getattr(record, "request_id", None) is None:
            rid = request_id_var.get()
            if rid is not None:
                record.request_id = rid
        return True


def configure_logging(level: str = "info") -> None:
    """Send the 'loopbend' loggers to stderr as JSON lines (idempotent).

    Uvicorn's own access line is switched off: the request middleware logs each request.
    """
    logger = logging.getLogger("loopbend")
    logger.setLevel(level.upper())
    if not any(getattr(h, _HANDLER_MARK, False) for h in logger.handlers):
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(JsonFormatter())
        handler.addFilter(RequestIdFilter())
        setattr(handler, _HANDLER_MARK, True)
        logger.addHandler(handler)
    logging.getLogger("uvicorn.access").disabled = True
