"""The CLI's persistent compilation cache folder (rotorjax._config): where it lives, and off."""

from rotorjax import _config


def test_cache_dir_from_environment(monkeypatch, tmp_path):
    monkeypatch.delenv("ROTORJAX_NO_CACHE", raising=False)
    monkeypatch.setenv("ROTORJAX_CACHE_DIR", str(tmp_path / "c"))
    assert _config.cache_dir() == str(tmp_path / "c")
    monkeypatch.delenv("ROTORJAX_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert _config.cache_dir() == str(tmp_path / "rotorjax" / "jax")
    monkeypatch.setenv("ROTORJAX_NO_CACHE", "1")
    assert _config.cache_dir() is None and _config.use_compilation_cache() is None
