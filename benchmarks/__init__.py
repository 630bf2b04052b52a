"""Benchmarks: scripts that time the project against what a user would otherwise do (DESIGN.md
section 6). Run each as `python -m benchmarks.NAME`."""

__all__: list[str] = []
