"""The key ring: which client a presented key belongs to, from every source; settings
that would make an identity ambiguous are refused."""

from __future__ import annotations

import hashlib

import pytest
from pydantic import ValidationError

from app.security import KeyRing, key_sha256
from app.settings import Settings


def test_each_source_names_its_client():
    ring = KeyRing(
        Settings(api_key="single-key", api_keys={"north": hashlib.sha256(b"north-key").hexdigest()})
    )
    ring.set_stored({"south": hashlib.sha256(b"south-key").hexdigest()})
    assert ring.enabled
    assert ring.client_for("single-key") == "default"
    assert ring.client_for("north-key") == "north"
    assert ring.client_for("south-key") == "south"
    assert ring.client_for("north-key ") is None and ring.client_for("") is None
    assert key_sha256("north-key") == hashlib.sha256(b"north-key").hexdigest()


def test_no_key_anywhere_means_open():
    ring = KeyRing(Settings())
    assert not ring.enabled
    ring.set_stored({"late": key_sha256("late-key")})  # a key added later switches it on
    assert ring.enabled and ring.client_for("late-key") == "late"


@pytest.mark.parametrize("keys", [{"north": "abc"}, {"bad name!": "0" * 64}, {"x" * 65: "0" * 64}])
def test_malformed_key_settings_are_refused(keys):
    with pytest.raises(ValidationError):
        Settings(api_keys=keys)


def test_default_cannot_be_two_clients():
    with pytest.raises(ValidationError, match="default"):
        Settings(api_key="k", api_keys={"default": "0" * 64})


def test_keys_from_the_environment_are_json(monkeypatch):
    digest = key_sha256("env-key")
    monkeypatch.setenv("LOOPBEND_API_KEYS", f'{{"clinic-a": "{digest.upper()}"}}')
    assert Settings().api_keys == {"clinic-a": digest}
