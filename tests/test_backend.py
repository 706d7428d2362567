import os

import pytest

from mitrack.render import backend


def test_find_llvm_is_new_enough():
    path = backend.find_llvm()
    assert path is not None and os.path.isfile(path)
    assert backend.llvm_major(path) >= backend.MIN_LLVM_MAJOR


def test_llvm_major_parsing():
    assert backend.llvm_major("/usr/lib/x86_64-linux-gnu/libLLVM-19.so") == 19
    assert backend.llvm_major("/usr/lib/llvm-17/lib/libLLVM.so.1") == 17


def test_init_sets_variant_and_loaded_llvm(mi):
    import drjit as dr

    assert mi.variant() == "llvm_ad_rgb"
    assert dr.detail.llvm_version()[0] >= backend.MIN_LLVM_MAJOR
    info = backend.describe()
    assert info["variant"] == "llvm_ad_rgb" and info["llvm_library"]


def test_unknown_variant_is_refused():
    with pytest.raises(backend.BackendError, match="unknown variant 'scalar_rgb'"):
        backend.init("scalar_rgb")


def test_missing_explicit_llvm_is_explained(monkeypatch):
    monkeypatch.setenv("MITRACK_LLVM", "/nonexistent/libLLVM-99.so")
    with pytest.raises(backend.BackendError, match="MITRACK_LLVM='/nonexistent/libLLVM-99.so'"):
        backend.find_llvm()
