import os
import subprocess
import sys
from pathlib import Path


def run_jax(env: dict[str, str]) -> str:
    code = (
        "from egoloc_jax.compile_cache import enable_compilation_cache as e; print(e());"
        "import jax; print(jax.config.jax_compilation_cache_dir)"
    )
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout


def test_cache_folder_reaches_jax(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    out = run_jax(env | {"EGOLOC_JAX_CACHE": str(tmp_path / "xla")}).split()
    assert out == [str(tmp_path / "xla"), str(tmp_path / "xla")]
    assert (tmp_path / "xla").is_dir()


def test_cache_can_be_turned_off(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    assert run_jax(env | {"EGOLOC_JAX_CACHE": "off"}).split()[0] == "None"
