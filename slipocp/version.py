"""The package version, in one place: ``pyproject.toml`` reads it from here, run folders and study
task identities record it (a new version never reuses an old task folder)."""

__version__ = "0.1.0"
