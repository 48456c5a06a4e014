"""A worker pipe's messages read on the event loop, without a thread.

``Inbox(conn)`` reads the parent's end of a ``multiprocessing`` duplex pipe (a Unix socket
pair) when the loop sees it readable, and ``receive()`` answers a future of the next whole
message: the same object ``conn.recv()`` would answer, ``EOFError`` once the other end is
closed, ``OSError`` if the pipe fails. Reads never block the loop: each takes what the
socket holds (``MSG_DONTWAIT``) and a message is unpickled once all of it is there, in
``multiprocessing.connection``'s framing (a 4-byte big-endian length, or -1 and an 8-byte
length, then the pickle).

Waiting in a thread instead (``run_in_executor(conn.recv)``) costs a thread's wake-up and
then the loop's: 0.35 ms a round trip on this project's 2-core machine against 0.16 ms
here (docs/PERFORMANCE.md).
"""

from __future__ import annotations

import asyncio
import os
import pickle
import socket
import struct
from multiprocessing.connection import Connection
from typing import Any

_CHUNK = 1 << 20
"""Most bytes taken from the socket per read."""


class Inbox:
    """The next messages of ``conn``, read on the running event loop (one ``receive`` at a
    time; every read of ``conn`` goes through here once the first ``receive`` has)."""

    def __init__(self, conn: Connection) -> None:
        self._sock = socket.socket(fileno=os.dup(conn.fileno()))
        self._buffer = bytearray()
        self._waiting: asyncio.Future | None = None
        self._reading: asyncio.AbstractEventLoop | None = None  # the loop watching the socket
        self._closed = False

    def receive(self) -> asyncio.Future:
        """A future of the next message (see the module's text)."""
        loop = asyncio.get_running_loop()
        if self._waiting is not None and not self._waiting.done():
            raise RuntimeError("one receive at a time")
        future = loop.create_future()
        if self._closed:
            future.set_exception(EOFError("the inbox is closed"))
            return future
        if self._settle(future):
            return future
        self._waiting, self._reading = future, loop
        loop.add_reader(self._sock.fileno(), self._readable)
        future.add_done_callback(self._done)
        return future

    def close(self) -> None:
        """Stop reading and close this end's duplicate of the pipe (``conn`` stays open)."""
        if self._closed:
            return
        self._closed = True
        self._stop_reading()
        if self._waiting is not None and not self._waiting.done():
            self._waiting.set_exception(EOFError("the inbox is closed"))
        self._sock.close()

    def _stop_reading(self) -> None:
        if self._reading is not None:
            self._reading.remove_reader(self._sock.fileno())
            self._reading = None

    def _done(self, future: asyncio.Future) -> None:
        if self._waiting is future:
            self._stop_reading()
            self._waiting = None

    def _readable(self) -> None:
        future = self._waiting
        if future is None or future.done():
            return
        try:
            chunk = self._sock.recv(_CHUNK, socket.MSG_DONTWAIT)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            self._stop_reading()
            future.set_exception(exc)
            return
        if not chunk:
            self._stop_reading()
            future.set_exception(EOFError())
            return
        self._buffer += chunk
        self._settle(future)

    def _settle(self, future: asyncio.Future) -> bool:
        """Answer ``future`` with the buffer's first whole message (or the error of one that
        does not unpickle) and stop watching the socket; False if none is whole yet."""
        try:
            message = self._pop()
        except Exception as exc:  # noqa: BLE001 - a message that does not unpickle
            self._stop_reading()
            future.set_exception(exc)
            return True
        if message is _NOTHING:
            return False
        self._stop_reading()
        future.set_result(message)
        return True

    def _pop(self) -> Any:
        """The first whole message of the buffer, removed from it; ``_NOTHING`` if there is
        none yet."""
        buffer = self._buffer
        if len(buffer) < 4:
            return _NOTHING
        (size,) = struct.unpack_from("!i", buffer)
        start = 4
        if size == -1:
            if len(buffer) < 12:
                return _NOTHING
            (size,) = struct.unpack_from("!Q", buffer, 4)
            start = 12
        if len(buffer) < start + size:
            return _NOTHING
        payload = bytes(buffer[start : start + size])
        del buffer[: start + size]
        return pickle.loads(payload)


_NOTHING = object()
"""No whole message yet."""
