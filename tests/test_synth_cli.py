"""`egoloc synth` and `egoloc sheets` end to end: write, validate, look."""

import json

import cv2
import numpy as np

from egoloc_jax.cli import main


def test_synth_writes_a_valid_corpus(tmp_path, capsys):
    out = tmp_path / "d"
    rc = main(
        [
            "synth",
            str(out),
            "--preset",
            "desktil",
            "--clips",
            "2",
            "--seed",
            "1",
            "--size",
            "96x64",
            "--workers",
            "1",
            "--clutter",
            "mixed",
        ]
    )
    assert rc == 0
    err = capsys.readouterr().err
    assert "2/2 clips" in err
    names = sorted(p.name for p in out.iterdir())
    assert names == ["desktil_00000", "desktil_00001"]
    levels = [json.loads((out / n / "gt" / "info.json").read_text())["clutter"] for n in names]
    assert levels == ["low", "mid"]
    assert main(["validate", str(out)]) == 0


def test_synth_rejects_bad_arguments(tmp_path, capsys):
    import pytest

    with pytest.raises(SystemExit):
        main(["synth", str(tmp_path), "--size", "wide"])
    assert main(["synth", str(tmp_path), "--clips", "-1"]) == 2


def test_contact_sheet_labels_frames():
    from egoloc_jax.synth import generate_clip
    from egoloc_jax.synth.sheets import contact_sheet, sheet_frames

    clip, gt = generate_clip("desktil", 0, 2, size=(96, 64))
    c, s = clip.annotations.contact[0], clip.annotations.separation[0]
    frames = sheet_frames(clip.meta.num_frames, c, s)
    assert len(frames) == 12 and c in frames and s in frames and frames == sorted(frames)
    img = contact_sheet(clip, gt.in_contact, frames, title="t")
    assert img.dtype == np.uint8 and img.shape[1] == 4 * 96
    assert cv2.imencode(".png", img)[0]
