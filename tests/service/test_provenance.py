"""The model fingerprint covers every source file of the solver: its Python, the steps
library's C driver and its JSON data; caches and other files do not count."""

from __future__ import annotations

import shutil

import pytest

from app.services import provenance


@pytest.fixture
def copy_of_solver(tmp_path, monkeypatch):
    import solver.api

    root = tmp_path / "solver"
    shutil.copytree(solver.api.source_root(), root, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(solver.api, "source_root", lambda: root)
    provenance.model_fingerprint.cache_clear()
    yield root
    provenance.model_fingerprint.cache_clear()


def _after(edit) -> str:
    provenance.model_fingerprint.cache_clear()
    before = provenance.model_fingerprint()
    edit()
    provenance.model_fingerprint.cache_clear()
    after = provenance.model_fingerprint()
    return "changed" if after != before else "same"


@pytest.mark.parametrize(
    "relative", ["engine/steps_driver.c", "validation/data/fe_fitted_case.json", "model/pdl.py"]
)
def test_an_edit_of_a_source_file_changes_the_fingerprint(copy_of_solver, relative):
    path = copy_of_solver / relative
    assert path.exists(), relative
    assert _after(lambda: path.write_bytes(path.read_bytes() + b"\n")) == "changed"


def test_other_files_do_not_count(copy_of_solver):
    (copy_of_solver / "engine" / "__pycache__").mkdir(exist_ok=True)
    pyc = copy_of_solver / "engine" / "__pycache__" / "x.pyc"
    assert _after(lambda: pyc.write_bytes(b"0")) == "same"
    assert _after(lambda: (copy_of_solver / "notes.txt").write_text("x")) == "same"
