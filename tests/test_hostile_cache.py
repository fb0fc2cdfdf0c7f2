"""verify loads cached libraries by name, so a build cache someone else can write is refused."""

from __future__ import annotations

import os

import pytest
from _hostile import cli, refused, tree

from travkan_codegen.errors import InputError
from travkan_codegen.verify.cffi_build import build_cache


@pytest.mark.parametrize("make", ["world-writable", "link"])
def test_a_cache_others_could_write_is_refused(tmp_path, monkeypatch, make):
    shared = tmp_path / "shared"
    shared.mkdir()
    if make == "world-writable":
        shared.chmod(0o777)
        cache = shared
    else:
        cache = tmp_path / "link"
        cache.symlink_to(shared)
    monkeypatch.setenv("TRAVKAN_BUILD_CACHE", str(cache))
    with pytest.raises(InputError, match=f"build cache {cache}: not a folder that only you can write"):
        build_cache()


def test_the_default_cache_is_private(tmp_path, monkeypatch):
    monkeypatch.delenv("TRAVKAN_BUILD_CACHE", raising=False)
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    root = build_cache()
    assert root == tmp_path / f"travkan-codegen-builds-{os.getuid()}" and root.stat().st_mode & 0o077 == 0


def test_verify_with_a_shared_cache_is_one_line(tmp_path):
    (tmp_path / "cache").mkdir()
    (tmp_path / "cache").chmod(0o777)
    before = tree(tmp_path)
    r = cli(tmp_path, "verify", env={"TRAVKAN_BUILD_CACHE": "cache"})  # the packaged model and manifest
    refused(r, "build cache cache: not a folder that only you can write", tmp_path, before)
