"""Clients and models generated from the committed openapi.json by tools nobody here wrote
(openapi-python-client, datamodel-code-generator), and the request examples the docs give."""

from __future__ import annotations

import importlib
import json
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "openapi.json"


def _generated(args: list[str], out_dir: Path, module: str) -> ModuleType:
    """Run the generator command ``args`` (it must succeed), then import ``module`` from
    ``out_dir``, where it wrote it."""
    done = subprocess.run(args, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    sys.path.insert(0, str(out_dir))
    try:
        return importlib.import_module(module)
    finally:
        sys.path.remove(str(out_dir))


def openapi_python_client(out_dir: Path) -> ModuleType:
    """The client package openapi-python-client generates from openapi.json, imported."""
    config = out_dir / "config.json"
    config.write_text(json.dumps({"post_hooks": []}))
    name = "loopbend_generated_client"
    return _generated(
        [
            sys.executable,
            "-m",
            "openapi_python_client",
            "generate",
            "--path",
            str(SPEC),
            "--output-path",
            str(out_dir / name),
            "--meta",
            "none",
            "--config",
            str(config),
        ],
        out_dir,
        name,
    )


def datamodel_codegen(out_dir: Path) -> ModuleType:
    """The pydantic v2 models datamodel-code-generator generates from openapi.json."""
    out = out_dir / "loopbend_generated_models.py"
    command = Path(sys.executable).with_name("datamodel-codegen")
    return _generated(
        [
            str(command),
            "--input",
            str(SPEC),
            "--input-file-type",
            "openapi",
            "--output-model-type",
            "pydantic_v2.BaseModel",
            "--output",
            str(out),
        ],
        out_dir,
        out.stem,
    )


_CURL = re.compile(r"curl[^\n]*?-X POST\s+\S*?(/v1/[\w/]+)[^`]*?-d '(\{.*?\})'", re.S)


def doc_examples() -> list[tuple[str, str, dict]]:
    """(where, route, body) of every JSON body the README and docs/*.md send with curl."""
    out = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for route, body in _CURL.findall(path.read_text()):
            text = re.sub(r"\\\n\s*", "", body)
            out.append((path.name, route, json.loads(text)))
    return out


def openapi_examples() -> list[tuple[str, str, dict]]:
    """(where, route, body) of every named request example in openapi.json."""
    spec = json.loads(SPEC.read_text())
    out = []
    for route, item in spec["paths"].items():
        op = item.get("post")
        if not op or "requestBody" not in op:
            continue
        media = op["requestBody"]["content"]["application/json"]
        for name, example in media.get("examples", {}).items():
            out.append((f"openapi {name}", route, example["value"]))
    return out
