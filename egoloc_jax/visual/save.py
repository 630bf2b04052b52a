"""`--save-prompts`: write exactly what a request sent, so that a person can look at it.

For a prompt saved under `name`, the folder receives `name.1.jpg`, `name.2.jpg`, ... (the JPEG bytes
that were sent, unchanged: their sha256 matches the sidecar and the call log) and `name.json`:
`{"role", "round", "anchor", "frames", "tiles": {"1": frame, ...}, "images": [{"file", "sha256",
"width", "height", "bytes", "detail", "tokens"}, ...], "tokens", "meta", and, when given, "prompt_id",
"system", "user"}`.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from egoloc_jax.visual.prompt_images import VisualPrompt

__all__ = ["default_name", "save_prompt_images"]

_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


def default_name(prompt: VisualPrompt) -> str:
    """A deterministic, collision-resistant file stem: role, round, anchor and the first image hash."""
    anchor = "none" if prompt.anchor is None else f"{prompt.anchor:06d}"
    return f"{prompt.role}-r{prompt.round}-a{anchor}-{prompt.images[0].sha256[:10]}"


def save_prompt_images(
    folder: str | Path,
    prompt: VisualPrompt,
    *,
    name: str | None = None,
    prompt_id: str | None = None,
    system: str | None = None,
    user: str | None = None,
) -> list[Path]:
    """Write the prompt's images and its JSON sidecar into `folder`; return the paths written."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    stem = _SAFE.sub("_", name) if name else default_name(prompt)
    if not stem.strip("._"):
        raise ValueError(f"name: {name!r} leaves no usable file name")
    written: list[Path] = []
    sidecar = prompt.to_json()
    for i, (image, summary) in enumerate(zip(prompt.images, sidecar["images"], strict=True), 1):
        path = out / f"{stem}.{i}.jpg"
        path.write_bytes(image.data)
        summary["file"] = path.name
        written.append(path)
    for key, value in (("prompt_id", prompt_id), ("system", system), ("user", user)):
        if value is not None:
            sidecar[key] = value
    meta_path = out / f"{stem}.json"
    meta_path.write_text(json.dumps(sidecar, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    written.append(meta_path)
    return written
