"""What the browser tests share: the app served by uvicorn on a free 127.0.0.1 port, and
Debian's Chromium driven by the playwright package (no browser download); without either
the test asking for it is skipped with the reason."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = Path(os.environ.get("LOOPBEND_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until_ready(base: str, proc: subprocess.Popen, timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    last = "no answer"
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"uvicorn exited with code {proc.returncode}")
        try:
            r = httpx.get(f"{base}/readyz", timeout=2.0)
            if r.status_code == 200:
                return
            if r.status_code == 404:  # no readiness route: liveness must do
                if httpx.get(f"{base}/healthz", timeout=2.0).status_code == 200:
                    return
            last = f"HTTP {r.status_code}"
        except httpx.HTTPError as exc:
            last = repr(exc)
        time.sleep(0.25)
    raise RuntimeError(f"the app did not become ready within {timeout_s:g} s ({last})")


@contextlib.contextmanager
def served_app(**env: str) -> Iterator[int]:
    """The app under uvicorn on a free 127.0.0.1 port with ``env`` added to the environment
    and no LOOPBEND_API_KEY (the pages are tested without authentication); yields the port
    once the app is ready, stops it at the end."""
    port = free_port()
    environ = {**os.environ, **env}
    environ.pop("LOOPBEND_API_KEY", None)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uvicorn",
            "app.main:app",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        cwd=ROOT,
        env=environ,
    )
    try:
        wait_until_ready(f"http://127.0.0.1:{port}", proc)
        yield port
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def sync_playwright_or_skip():
    """playwright's ``sync_playwright``; skips the test without Chromium or playwright."""
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} not found: install Debian's chromium (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        pytest.skip(f"the playwright package is not installed ({exc})")
    return sync_playwright
