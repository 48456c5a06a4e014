"""Docs render offline and the committed openapi.json equals the generated spec."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXTERNAL = re.compile(r"""(?:src|href|url)\s*[=(]\s*["']?(?:https?:)?//""", re.I)


@pytest.mark.parametrize("path", ["/docs", "/redoc"])
def test_docs_reference_no_external_host(client, path):
    r = client.get(path)
    assert r.status_code == 200
    html = r.text
    assert not EXTERNAL.search(html), EXTERNAL.search(html)
    assets = re.findall(r"""(?:src|href)=["']([^"']+)["']""", html)
    assert assets, "expected local script/style assets"
    for asset in assets:
        assert asset.startswith("/"), asset
        assert client.get(asset).status_code == 200, asset


def test_openapi_json_in_sync(client):
    committed = json.loads((ROOT / "openapi.json").read_text())
    assert committed == client.app.openapi(), "regenerate with: .venv/bin/loopbend openapi"


def test_every_route_documented(client):
    spec = client.app.openapi()
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            assert op.get("summary"), f"{method} {path} lacks a summary"
            assert op.get("description"), f"{method} {path} lacks a description"
            if method == "post" and "requestBody" in op:  # a rerun takes no body
                content = op["requestBody"]["content"]["application/json"]
                assert content.get("examples"), f"{method} {path} lacks request examples"
