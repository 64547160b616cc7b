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


def test_checks_without_callbacks_leaves_a_mode_given_and_an_imported_equinox(monkeypatch):
    """``EQX_ON_ERROR=nan`` only where neither the user nor an earlier import decided it (the
    subprocess test in tests/test_programs.py checks the effect on a program)."""
    import os

    monkeypatch.setenv("EQX_ON_ERROR", "raise")
    _config.checks_without_callbacks()
    assert os.environ["EQX_ON_ERROR"] == "raise"
    monkeypatch.delenv("EQX_ON_ERROR")
    import equinox  # noqa: F401 - imported (tests/conftest.py imports it first anyway)

    _config.checks_without_callbacks()  # too late to change equinox's mode: nothing set
    assert "EQX_ON_ERROR" not in os.environ
