"""The service image, built by ``.ci/image`` (or by hand), started and used as a client would.

``LOOPBEND_TEST_IMAGE`` names the image (``.ci/image`` exports it, with ``DOCKER_HOST`` of its
private engine and ``LOOPBEND_TEST_DOCKER``, the client); without it, or without a Docker
engine that answers, the tests are skipped with the reason. Containers run on the host's
network bound to 127.0.0.1 on a free port: no traffic leaves 127.0.0.1.

With a named volume: ready (GET /readyz) without compiling a solver library (the image's
build cache is unchanged), one POST /v1/optimise {} answers what an in-process call
answers, a plan survives a container restart, the image's HEALTHCHECK says healthy and
no process runs as uid 0. With a data directory owned by root bind-mounted: the start
fails (non-zero exit) with a message, not a traceback.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import uuid

import httpx
import pytest

pytestmark = pytest.mark.slow

IMAGE = os.environ.get("LOOPBEND_TEST_IMAGE", "")
DOCKER = os.environ.get("LOOPBEND_TEST_DOCKER", "docker")
DATA = "/home/loopbend/data"
"""The image's data directory (Dockerfile: LOOPBEND_DATA_DIR, the VOLUME)."""
CACHE = "/home/loopbend/build-cache"
"""The image's compiled-library cache (Dockerfile: LOOPBEND_BUILD_CACHE)."""
IPOPT_WALL_S = 300.0
"""IPOPT's wall-time limit in the container and in-process: the interactive 5 s would let
the machine's load decide where an optimisation stops."""
BENDS_TOL_DEG = 1e-4
"""Bends and final angles: container against in-process (same model, same wheels; the
compiled and interpreted evaluations may differ in the last bits)."""
READY_TIMEOUT_S = 300.0


def _skip_reason() -> str | None:
    if not IMAGE:
        why = os.environ.get("LOOPBEND_TEST_IMAGE_SKIP", "")
        return "no image built: " + (
            why or "LOOPBEND_TEST_IMAGE is not set (.ci/image builds the image and runs this test)"
        )
    if shutil.which(DOCKER) is None:
        return f"no Docker client {DOCKER!r}"
    try:
        probe = subprocess.run(
            [DOCKER, "image", "inspect", IMAGE], capture_output=True, text=True, timeout=30
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"no Docker engine answers: {exc}"
    if probe.returncode != 0:
        return f"image {IMAGE} not found or no engine: {probe.stderr.strip()[:200]}"
    return None


_REASON = _skip_reason()
if _REASON:
    pytestmark = [pytest.mark.slow, pytest.mark.skip(reason=_REASON)]


def docker(*args: str, timeout_s: float = 120.0, check: bool = True) -> str:
    """Run the Docker client; its stdout (stderr joined on failure)."""
    done = subprocess.run([DOCKER, *args], capture_output=True, text=True, timeout=timeout_s)
    if check and done.returncode != 0:
        raise AssertionError(f"docker {' '.join(args)}: {done.returncode}\n{done.stderr}")
    return done.stdout


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_container(name: str, port: int, mount: str, *extra: str) -> None:
    """Start the image detached on the host network, bound to 127.0.0.1:``port``, with
    ``mount`` (a volume name or a host path) at the data directory."""
    docker(
        "run",
        "-d",
        "--name",
        name,
        "--network",
        "host",
        "--health-interval",
        "2s",  # the image's own probe, asked more often than its 30 s
        "-e",
        "LOOPBEND_HOST=127.0.0.1",
        "-e",
        f"LOOPBEND_PORT={port}",
        "-e",
        f"LOOPBEND_IPOPT_MAX_WALL_S={IPOPT_WALL_S}",
        "-v",
        f"{mount}:{DATA}",
        *extra,
        IMAGE,
    )


def logs(name: str) -> str:
    """The container's output, stdout and stderr."""
    done = subprocess.run([DOCKER, "logs", name], capture_output=True, text=True, timeout=60)
    return done.stdout + done.stderr


def state(name: str) -> dict:
    return json.loads(docker("inspect", "-f", "{{json .State}}", name))


def wait_ready(client: httpx.Client, name: str) -> float:
    """Seconds until GET /readyz answers 200 (the container must keep running)."""
    started = time.monotonic()
    while time.monotonic() - started < READY_TIMEOUT_S:
        current = state(name)
        assert current["Running"], logs(name)[-3000:]
        try:
            if client.get("/readyz").status_code == 200:
                return time.monotonic() - started
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"not ready in {READY_TIMEOUT_S} s\n" + logs(name)[-3000:])


def in_process_optimise() -> dict:
    """The default optimisation, run here with the container's IPOPT time limit."""
    from app.services.jobs import JOBS
    from app.settings import reread_environment

    os.environ["LOOPBEND_IPOPT_MAX_WALL_S"] = str(IPOPT_WALL_S)
    reread_environment()
    try:
        return JOBS["optimise"]({})
    finally:
        os.environ.pop("LOOPBEND_IPOPT_MAX_WALL_S")
        reread_environment()


def report(text: str) -> None:
    """A measured number, shown with ``-s`` (``.ci/image`` passes it)."""
    print(f"image test: {text}", file=sys.stderr)


@pytest.fixture
def names():
    """Unique container and volume names; both removed afterwards."""
    suffix = uuid.uuid4().hex[:10]
    made = {"container": f"loopbend-test-{suffix}", "volume": f"loopbend-test-{suffix}"}
    yield made
    docker("rm", "-f", made["container"], check=False)
    docker("volume", "rm", "-f", made["volume"], check=False)


def test_container_serves_keeps_plans_and_is_healthy(names):
    name, port = names["container"], free_port()
    docker("volume", "create", names["volume"])
    run_container(name, port, names["volume"])
    client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=IPOPT_WALL_S + 60)
    try:
        report(f"first start ready in {wait_ready(client, name):.1f} s")
        # no compiler work at start: the image's compiled libraries were used as they are
        changed = docker("diff", name).splitlines()
        rebuilt = [line for line in changed if f" {CACHE}/" in line]
        assert rebuilt == [], rebuilt

        r = client.post("/v1/optimise", json={})
        assert r.status_code == 200, r.text
        served = r.json()
        direct = in_process_optimise()
        assert served["solver"]["status"] == direct["solver"]["status"] == "converged"
        for group, field in [
            ("bends", "tip_back_deg"),
            ("bends", "toe_in_deg"),
            ("final", "tip_deg"),
            ("final", "rotation_deg"),
        ]:
            assert served[group][field] == pytest.approx(direct[group][field], abs=BENDS_TOL_DEG)
        assert served["model_version"] == direct["model_version"]

        body = {"kind": "simulate", "request": {"history_every": 1500}, "reference": "img-1"}
        r = client.post("/v1/plans", json=body)
        assert r.status_code == 201, r.text
        plan = r.json()

        started = time.monotonic()
        docker("restart", "-t", "60", name, timeout_s=180)
        wait_ready(client, name)
        report(f"restart to ready in {time.monotonic() - started:.1f} s")
        r = client.get(f"/v1/plans/{plan['id']}")
        assert r.status_code == 200, r.text
        assert r.json() == plan

        deadline = time.monotonic() + 90
        while (health := state(name)["Health"]["Status"]) != "healthy":
            assert health == "starting" and time.monotonic() < deadline, state(name)["Health"]
            time.sleep(1)

        uids = docker("exec", name, "sh", "-c", "grep -h '^Uid:' /proc/[0-9]*/status")
        real_uids = {int(line.split()[1]) for line in uids.splitlines()}
        assert real_uids and 0 not in real_uids, uids
        pid1 = docker("exec", name, "cat", "/proc/1/cmdline").replace("\0", " ")
        assert "loopbend" in pid1  # the uids above include the service's own
        report(f"process uids {sorted(real_uids)}")
    finally:
        client.close()


def test_root_owned_data_directory_fails_the_start_clearly(names, tmp_path):
    data = tmp_path / "root-owned"
    data.mkdir(mode=0o755)
    if os.getuid() == 0:
        os.chown(data, 0, 0)
    elif os.getuid() == 10001:
        pytest.skip("the test runs as the image's own uid: the directory would be writable")
    name = names["container"]
    run_container(name, free_port(), str(data))
    deadline = time.monotonic() + READY_TIMEOUT_S
    while (current := state(name))["Running"]:
        assert time.monotonic() < deadline, "the container kept running"
        time.sleep(0.5)
    log = logs(name)
    assert current["ExitCode"] != 0, log[-3000:]
    assert "Traceback" not in log, log[-3000:]  # one clear line, not a traceback
    assert DATA in log, log[-3000:]  # the message names the directory to fix
