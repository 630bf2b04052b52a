"""A corpus run's progress: rewritten in place on a terminal, whole lines now and then in a file."""

from __future__ import annotations

import io

from egoloc_jax.motion.stage import StageTimings
from egoloc_jax.pipeline.progress import RunProgress
from egoloc_jax.pipeline.runner import RunSummary


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _summary() -> RunSummary:
    summary = RunSummary(clips=4, clip_trials_done=3, clip_trials_skipped=2, failed=1, calls=17)
    summary.motion = StageTimings()
    summary.motion.clips = 2
    summary.motion_reused = 1
    summary.usd = 0.25
    return summary


def test_text_counts_finished_clip_trials_of_the_listed_total() -> None:
    text = RunProgress(True, _summary(), trials=2, stream=io.StringIO()).text(0.0)
    assert "4 clips listed, motion 2 computed + 1 reused" in text
    assert "5 of 8 clip-trials finished (2 before this run, 1 failed)" in text
    assert text.endswith("17 VLM calls, $0.25")


def test_a_file_gets_whole_lines_at_the_interval_and_a_last_line() -> None:
    log = io.StringIO()
    progress = RunProgress(True, _summary(), trials=2, stream=log, line_every_s=3600.0)
    assert not progress.terminal and progress.every_s == 3600.0
    progress.maybe_print()  # too soon after the start: nothing
    assert log.getvalue() == ""
    progress.maybe_print(force=True)
    progress.done()
    lines = log.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in log.getvalue()
    assert all("clip-trials finished" in line for line in lines)


def test_a_terminal_gets_one_line_rewritten_in_place() -> None:
    tty = _Terminal()
    progress = RunProgress(None, _summary(), trials=2, stream=tty)  # None: on because a terminal
    assert progress.enabled and progress.every_s == 1.0
    progress.maybe_print(force=True)
    progress.done()
    out = tty.getvalue()
    assert out.startswith("\r[") and out.count("\r") == 2 and out.endswith("\n")


def test_off_by_default_off_a_terminal_and_when_disabled() -> None:
    for enabled, stream in ((None, io.StringIO()), (False, _Terminal())):
        progress = RunProgress(enabled, _summary(), trials=2, stream=stream)
        progress.maybe_print(force=True)
        progress.done()
        assert stream.getvalue() == ""
