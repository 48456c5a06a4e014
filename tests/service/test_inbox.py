"""The pool's pipe reader (app.inbox) against multiprocessing's own Connection.recv."""

from __future__ import annotations

import asyncio
import multiprocessing
import pickle
import struct
import threading
import time

import pytest

from app.inbox import Inbox

MESSAGES = [
    None,
    ("progress", 3, 0.25),
    {"big": b"x" * (3 << 20), "rows": list(range(50_000))},  # several reads of 1 MiB
    "",
    [1.5] * 10,
]


def _pipe():
    return multiprocessing.get_context("spawn").Pipe(duplex=True)


def test_messages_equal_what_recv_answers() -> None:
    """Every message, small and split over many reads, equals Connection.recv's answer."""
    ours, theirs = _pipe()
    ref_a, ref_b = _pipe()

    async def main() -> list:
        inbox = Inbox(ours)
        got = []
        for message in MESSAGES:
            threading.Thread(target=theirs.send, args=(message,)).start()
            got.append(await asyncio.wait_for(inbox.receive(), 10))
        inbox.close()
        return got

    got = asyncio.run(main())
    expected = []
    for message in MESSAGES:
        threading.Thread(target=ref_b.send, args=(message,)).start()
        expected.append(ref_a.recv())
    assert got == expected


def test_two_messages_in_one_read_are_both_kept() -> None:
    ours, theirs = _pipe()
    theirs.send("first")
    theirs.send({"second": 2})
    time.sleep(0.05)  # both in the socket before the first read

    async def main() -> tuple:
        inbox = Inbox(ours)
        first = await asyncio.wait_for(inbox.receive(), 5)
        return first, await asyncio.wait_for(inbox.receive(), 5)

    assert asyncio.run(main()) == ("first", {"second": 2})


def test_closed_other_end_is_eof() -> None:
    ours, theirs = _pipe()
    theirs.send("last")
    theirs.close()

    async def main() -> None:
        inbox = Inbox(ours)
        assert await asyncio.wait_for(inbox.receive(), 5) == "last"
        with pytest.raises(EOFError):
            await asyncio.wait_for(inbox.receive(), 5)

    asyncio.run(main())


def test_a_slow_message_does_not_block_the_loop() -> None:
    """A message written in pieces with pauses: the loop runs other work meanwhile."""
    ours, theirs = _pipe()
    payload = pickle.dumps(list(range(100_000)))
    framed = struct.pack("!i", len(payload)) + payload

    def write_slowly() -> None:
        for i in range(0, len(framed), len(framed) // 5 + 1):
            theirs._send(framed[i : i + len(framed) // 5 + 1])  # noqa: SLF001 - raw bytes
            time.sleep(0.05)

    async def main() -> tuple[list, int]:
        ticks = 0
        inbox = Inbox(ours)
        threading.Thread(target=write_slowly).start()
        pending = inbox.receive()
        while not pending.done():
            ticks += 1
            await asyncio.sleep(0.005)
        return pending.result(), ticks

    message, ticks = asyncio.run(main())
    assert message == list(range(100_000))
    assert ticks >= 20  # about 0.25 s of writing at 5 ms a tick: the loop kept running


def test_long_framing_is_read() -> None:
    """The -1 and 8-byte length header that Connection uses above 2 GiB."""
    ours, theirs = _pipe()
    payload = pickle.dumps({"long": True})
    theirs._send(struct.pack("!i", -1) + struct.pack("!Q", len(payload)) + payload)  # noqa: SLF001

    async def main():
        return await asyncio.wait_for(Inbox(ours).receive(), 5)

    assert asyncio.run(main()) == {"long": True}


def test_cancelled_receive_stops_reading_and_the_next_gets_the_message() -> None:
    ours, theirs = _pipe()

    async def main():
        inbox = Inbox(ours)
        first = inbox.receive()
        first.cancel()
        await asyncio.sleep(0)
        theirs.send("after")
        return await asyncio.wait_for(inbox.receive(), 5)

    assert asyncio.run(main()) == "after"


def test_one_receive_at_a_time() -> None:
    ours, _ = _pipe()

    async def main() -> None:
        inbox = Inbox(ours)
        inbox.receive()
        with pytest.raises(RuntimeError):
            inbox.receive()
        inbox.close()

    asyncio.run(main())
