"""The corpus runner: the motion stage in batches, then the VLM stage across all clips at once.

`run_corpus` is a function over a shard of clips (a corpus folder, or an explicit list of clip
folders), so a scale-out layer can hand each worker its shard. Output, in OUT:

- results.jsonl: one line per clip and trial, appended and flushed as each finishes (see
  pipeline.results); a rerun skips the (clip, trial) pairs already "ok";
- vlm_cache.sqlite: every VLM answer, content-addressed, so a resumed or repeated run never pays
  for an answer twice (and `replay` serves from it alone);
- dynamics/<clip>.npz: the motion stage's output per clip (egoloc dynamics' format);
- prompts/<clip>/trial<k>/: with save_prompts, exactly what the VLM was shown;
- run.json: the run's manifest (method, VLM endpoint and model, never a key).

The VLM stage is bounded only by the orchestrator's limits (concurrency, RPM, TPM, budget) and by
`max_clips_in_flight`, which caps the memory of clips waiting on the VLM.
"""

from __future__ import annotations

import asyncio
import json
import signal
import sys
import threading
import time
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import jax
import numpy as np

from egoloc_jax.baselines.strategies import localize_clip
from egoloc_jax.io.corpus import CorpusEntry, iter_corpus
from egoloc_jax.io.reader import open_clip
from egoloc_jax.kernels.sampling import sample_anchor
from egoloc_jax.motion.record import ClipMotion
from egoloc_jax.motion.reuse import MotionReuse, write_motion_options
from egoloc_jax.motion.stage import MotionOptions, StageTimings, run_motion
from egoloc_jax.orchestrator import (
    BudgetExhausted,
    BudgetLimits,
    Draining,
    Orchestrator,
    OrchestratorConfig,
)
from egoloc_jax.pipeline.config import MethodConfig
from egoloc_jax.pipeline.progress import RunProgress
from egoloc_jax.pipeline.results import ResultsFile
from egoloc_jax.pipeline.vlm_roles import ClipFrames, OrchestratedRoles, RolePrompts

__all__ = [
    "RunOptions",
    "RunSummary",
    "VLMEndpoint",
    "anchor_drawer",
    "run_corpus",
    "run_corpus_async",
]


@dataclass(frozen=True)
class VLMEndpoint:
    """Where the VLM is. kind "sim" starts the simulated VLM on 127.0.0.1 for the run.

    For a real endpoint give base_url, model and provider (openai, azure, gemini-openai, vllm,
    ollama); the key is read from the environment variable api_key_env (or the provider's
    default), never stored.
    """

    kind: str = "sim"
    base_url: str | None = None
    model: str = "gpt-4o"
    provider: str = "openai"
    api_key_env: str | None = None
    sim_error_scale: float = 1.0
    sim_seed: int = 0
    sim_latency_ms: float = 0.0
    sim_log: Path | None = None

    def manifest(self) -> dict[str, Any]:
        out = {"kind": self.kind, "model": self.model, "provider": self.provider}
        if self.kind == "sim":
            out |= {"error_scale": self.sim_error_scale, "seed": self.sim_seed}
        else:
            out |= {"base_url": self.base_url, "api_key_env": self.api_key_env}
        return out


@dataclass(frozen=True)
class RunOptions:
    """How a corpus run goes. Every field has a sensible default.

    motion_dir: a folder of motion records (`egoloc dynamics --out DIR`, or an earlier run's
        OUT/dynamics) to reuse instead of recomputing the motion stage, so that many method variants
        over one corpus compute it once. A record is reused only when it was made with the same motion
        options (`motion_options.json` beside it; for a folder without one, the same N_ac and mode);
        any other clip goes through the motion stage as usual. Without it, a resumed run still
        reuses the records it saved in OUT/dynamics before it stopped (under the same options).
    progress: True prints progress to standard error, False never, None (the default) only when
        it is a terminal: there a line rewritten every second, into a file a line a minute.
    handle_signals: on SIGTERM or SIGINT (in the main thread), stop gracefully: no new clip-trial
        and no new VLM request starts, the requests in flight finish and are cached, finished
        clip-trials are written, and the run returns with `summary.interrupted` set. A rerun then
        sends no request twice. A second signal stops at once.
    """

    trials: int = 5
    seed: int = 0
    method: MethodConfig = field(default_factory=MethodConfig)
    motion: MotionOptions | None = None
    concurrency: int = 64
    rpm: float | None = None
    tpm: float | None = None
    budget_usd: float | None = None
    replay: bool = False
    save_prompts: bool = False
    max_clips_in_flight: int = 512
    progress: bool | None = None
    motion_dir: Path | str | None = None
    handle_signals: bool = True


@dataclass
class RunSummary:
    clips: int = 0
    clip_trials_done: int = 0
    clip_trials_skipped: int = 0
    failed: int = 0
    events: int = 0
    calls: int = 0
    requests: int = 0
    cached_calls: int = 0
    tokens: int = 0
    usd: float = 0.0
    wall_s: float = 0.0
    motion: StageTimings = field(default_factory=StageTimings)
    motion_reused: int = 0
    budget_stopped: bool = False
    interrupted: str | None = None

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    def describe(self, simulated: bool) -> str:
        m = self.motion
        lines = [
            f"clips: {self.clips}; clip-trials run {self.clip_trials_done}, skipped (done before) "
            f"{self.clip_trials_skipped}, failed {self.failed}",
            f"events: {self.events}; VLM calls {self.calls} ({self.cached_calls} from cache), "
            f"billed requests {self.requests}, tokens {self.tokens}, cost ${self.usd:.2f}",
            f"time: {self.wall_s:.1f} s wall; motion stage {m.clips} clips, {m.frames} frames: "
            f"decode {m.decode_s:.1f} s, compile {m.compile_s:.1f} s ({m.compiles} shapes), "
            f"compute {m.compute_s:.1f} s"
            + (f"; {self.motion_reused} clips' motion reused" if self.motion_reused else ""),
        ]
        if self.budget_stopped:
            lines.append("stopped early: the budget was reached")
        if self.interrupted:
            lines.append(
                f"stopped early by {self.interrupted}: requests in flight were received and cached; "
                "rerun the same command to resume"
            )
        if simulated:
            lines.append(
                "(simulated VLM: tokens and cost are what GPT-4o would bill; they measure the pipeline)"
            )
        return "\n".join(lines)


@jax.jit
def _draw_index(base, minimum, attempt, weights, available):
    # One compiled call per draw: eager fold_ins cost several dispatches each, about 8 ms a draw.
    key = jax.random.fold_in(jax.random.fold_in(base, minimum), attempt)
    return sample_anchor(key, weights, available)[0]


def _clip_key(seed: int, trial: int, clip: str) -> jax.Array:
    key = jax.random.fold_in(jax.random.PRNGKey(seed), trial)
    return jax.random.fold_in(key, zlib.crc32(clip.encode()))


def anchor_drawer(seed: int, trial: int, clip: str, n_ac: int):
    """Anchor sampling with exclusion, from the kernel, seeded by (seed, trial, clip)."""
    base = _clip_key(seed, trial, clip)

    def draw(minimum: int, attempt: int, weights: np.ndarray, available: np.ndarray) -> int:
        k = max(n_ac, len(weights))
        w = np.zeros(k, np.float32)
        a = np.zeros(k, bool)
        w[: len(weights)] = weights
        a[: len(available)] = available
        return int(_draw_index(base, np.int32(minimum), np.int32(attempt), w, a))

    return draw


def _usage_of(calls: Sequence[dict[str, Any]]) -> dict[str, Any]:
    total: dict[str, Any] = {
        "requests": 0,
        "prompt_tokens": 0,
        "completion_tokens": 0,
        "usd": 0.0,
        "seconds": 0.0,
    }
    for call in calls:
        usage = call.get("usage", {})
        for key in total:
            total[key] += usage.get(key, 0) or 0
    total["calls"] = len(calls)
    total["cached_calls"] = sum(bool(c.get("cached")) for c in calls)
    return total


class _Run:
    def __init__(
        self,
        out: Path,
        options: RunOptions,
        orch: Orchestrator,
        summary: RunSummary,
        prompts: RolePrompts,
    ):
        self.out = out
        self.options = options
        self.orch = orch
        self.summary = summary
        self.prompts = prompts
        self.results = ResultsFile(out / "results.jsonl")
        self.in_flight = asyncio.Semaphore(options.max_clips_in_flight)
        self.stop_new = False

    def record(self, motion: ClipMotion, trial: int, **fields: Any) -> dict[str, Any]:
        base = {
            "clip": motion.name,
            "trial": trial,
            "status": "ok",
            "error": None,
            "mode": motion.mode,
            "contact": [],
            "separation": [],
            "segments": [],
            "calls": [],
            "usage": _usage_of([]),
            "seed": self.options.seed,
            "n_pools": len(motion.anchor_pools()),
            "used_uniform": motion.used_uniform,
            "flags": motion.flags,
        }
        return base | fields

    async def clip_trial(self, motion: ClipMotion, clip_dir: Path, trial: int) -> None:
        start = time.perf_counter()
        try:
            if motion.status != "ok":
                raise RuntimeError(motion.error or "motion stage failed")
            reader = open_clip(clip_dir)
            hands = reader.hands()
            frames = ClipFrames(reader.read_rgb, reader.num_frames, key=str(clip_dir.resolve()))
            save_dir = (
                self.out / "prompts" / motion.name / f"trial{trial}"
                if self.options.save_prompts
                else None
            )
            roles = OrchestratedRoles(
                self.orch,
                frames,
                hands,
                clip_id=motion.name,
                trial=trial,
                config=self.options.method,
                prompts=self.prompts,
                save_dir=save_dir,
            )
            found = await localize_clip(
                self.options.method,
                pools=motion.anchor_pools(),
                roles=roles,
                draw=anchor_drawer(self.options.seed, trial, motion.name, self.options.method.n_ac),
                hands=hands,
                num_frames=motion.num_frames,
                fps=motion.fps,
                clip=motion.name,
                seed=self.options.seed,
                trial=trial,
            )
            reader.close()
            calls = [c.to_json() for c in found.calls]
            line = self.record(
                motion,
                trial,
                contact=list(found.timeline.contact),
                separation=list(found.timeline.separation),
                segments=[list(s) for s in found.timeline.segments],
                calls=calls,
                usage=_usage_of(calls) | {"wall_s": time.perf_counter() - start},
                raw_contact=list(found.raw_contact),
                raw_separation=list(found.raw_separation),
                raw_contact_confirmed=list(found.raw_contact_confirmed),
                raw_separation_confirmed=list(found.raw_separation_confirmed),
                doubled_checks=[list(c) for c in found.doubled_checks],
            )
        except Draining:
            return  # stopped mid-clip: no line, so a resumed run redoes it (its answers are cached)
        except BudgetExhausted as exc:
            self.stop_new = True
            self.summary.budget_stopped = True
            line = self.record(motion, trial, status="failed", error=f"budget exhausted: {exc}")
        except Exception as exc:  # a failing clip is recorded, and the run goes on
            line = self.record(motion, trial, status="failed", error=f"{type(exc).__name__}: {exc}")
        self.results.append(line)
        s = self.summary
        s.clip_trials_done += 1
        s.failed += line["status"] != "ok"
        s.events += len(line["contact"]) + len(line["separation"])
        s.calls += line["usage"]["calls"]
        s.cached_calls += line["usage"]["cached_calls"]
        s.requests += line["usage"]["requests"]
        s.tokens += line["usage"]["prompt_tokens"] + line["usage"]["completion_tokens"]
        s.usd += line["usage"]["usd"]


def _entries(corpus: str | Path | Sequence[str | Path]) -> Iterable[CorpusEntry]:
    if isinstance(corpus, str | Path):
        yield from iter_corpus(corpus)
        return
    for path in corpus:
        yield from iter_corpus(path)


async def run_corpus_async(
    corpus: str | Path | Sequence[str | Path],
    out: str | Path,
    *,
    vlm: VLMEndpoint | None = None,
    options: RunOptions | None = None,
) -> RunSummary:
    """Run EgoLoc over a corpus folder (or a list of clip folders, a shard) into `out`."""
    vlm = vlm or VLMEndpoint()
    options = options or RunOptions()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "dynamics").mkdir(exist_ok=True)
    summary = RunSummary()
    started = time.perf_counter()
    prompts = RolePrompts.load()  # read once: the manifest records it, every clip-trial uses it
    manifest = {
        "format": "egoloc-run/1",
        "corpus": str(corpus) if isinstance(corpus, str | Path) else [str(p) for p in corpus],
        "vlm": vlm.manifest(),
        "method": asdict(options.method) | {"name": options.method.name},
        "trials": options.trials,
        "seed": options.seed,
        "prompts": {p.id: p.cache_version for p in prompts.__dict__.values()},
    }
    (out / "run.json").write_text(json.dumps(manifest, indent=1))

    sim = None
    base_url = vlm.base_url
    if vlm.kind == "sim":
        from egoloc_jax.simvlm import BackgroundSimVLM, SimVLMConfig

        sim = BackgroundSimVLM(
            SimVLMConfig(
                seed=vlm.sim_seed,
                error_scale=vlm.sim_error_scale,
                latency_ms=vlm.sim_latency_ms,
                log_path=vlm.sim_log,
            )
        )
        base_url = sim.start()
    elif not base_url:
        raise ValueError("VLMEndpoint.base_url: required for a real endpoint")
    config = OrchestratorConfig(
        base_url=str(base_url),
        model=vlm.model,
        provider="local" if vlm.kind == "sim" else vlm.provider,
        api_key_env=None if vlm.kind == "sim" else vlm.api_key_env,
        concurrency=options.concurrency,
        rpm=options.rpm,
        tpm=options.tpm,
        budget=BudgetLimits(usd=options.budget_usd),
        cache_path=out / "vlm_cache.sqlite",
        replay=options.replay,
        progress=False,
    )
    method = options.method
    motion_options = options.motion or MotionOptions(
        n_adj=method.n_adj, n_ac=method.n_ac, force_2d=method.sampling == "2d"
    )
    loop = asyncio.get_running_loop()
    motion_queue: asyncio.Queue[ClipMotion | None] = asyncio.Queue()
    clip_dirs: dict[str, Path] = {}
    reuse = MotionReuse(options.motion_dir, motion_options)
    # A resumed run (after a stop, a kill or a crash) finds the records it saved before, under the
    # same options, so the clips it had not finished skip the motion stage too. Read before the
    # options file is rewritten, so records made under other options are never taken.
    own = MotionReuse(out / "dynamics", motion_options)
    write_motion_options(out / "dynamics", motion_options)

    stop_feeding = threading.Event()  # set on a graceful stop: no more clips into the motion stage

    def motion_worker() -> None:
        def entries() -> Iterable[CorpusEntry]:
            for entry in _entries(corpus):
                if stop_feeding.is_set():
                    if entry.reader is not None:
                        entry.reader.close()
                    break
                clip_dirs[entry.name] = entry.path
                summary.clips += 1
                # A resumed run skips the motion stage of clips whose every trial is done.
                if all(run.results.is_done(entry.name, t) for t in range(options.trials)):
                    summary.clip_trials_skipped += options.trials
                    if entry.reader is not None:
                        entry.reader.close()
                    continue
                reused = reuse.load(entry.name) or own.load(entry.name)
                if reused is not None:
                    if entry.reader is not None:
                        entry.reader.close()
                    summary.motion_reused += 1
                    loop.call_soon_threadsafe(motion_queue.put_nowait, reused)
                    continue
                yield entry

        try:
            for record in run_motion(entries(), motion_options, timings=summary.motion):
                if record.status == "ok":
                    record.save(out / "dynamics" / f"{record.name}.npz")
                loop.call_soon_threadsafe(motion_queue.put_nowait, record)
        finally:
            loop.call_soon_threadsafe(motion_queue.put_nowait, None)

    try:
        async with Orchestrator(config) as orch:
            run = _Run(out, options, orch, summary, prompts)
            worker = loop.run_in_executor(None, motion_worker)
            tasks: set[asyncio.Task[None]] = set()
            progress = RunProgress(options.progress, summary, options.trials)

            def graceful_stop(name: str) -> None:
                if run.stop_new and summary.interrupted:
                    for task in tasks:  # the second signal: stop at once
                        task.cancel()
                    return
                run.stop_new = True
                summary.interrupted = name
                stop_feeding.set()
                orch.drain()
                motion_queue.put_nowait(None)
                print(
                    f"\n{name}: stopping; {orch.in_flight} VLM requests in flight finish and are "
                    "cached (send it again to stop at once)",
                    file=sys.stderr,
                    flush=True,
                )

            installed = (
                _install_signal_handlers(loop, graceful_stop) if options.handle_signals else []
            )
            while True:
                motion = await motion_queue.get()
                if motion is None or run.stop_new:
                    break
                for trial in range(options.trials):
                    if run.results.is_done(motion.name, trial):
                        summary.clip_trials_skipped += 1
                        continue
                    if run.stop_new:
                        break
                    await run.in_flight.acquire()
                    task = asyncio.create_task(
                        run.clip_trial(motion, clip_dirs[motion.name], trial)
                    )
                    tasks.add(task)
                    task.add_done_callback(lambda t: (tasks.discard(t), run.in_flight.release()))
                progress.maybe_print()
            await worker
            while tasks:
                await asyncio.wait(set(tasks), timeout=1.0)
                progress.maybe_print()
            for signum in installed:
                loop.remove_signal_handler(signum)
            run.results.close()
            progress.done()
    finally:
        if sim is not None:
            sim.stop()
    summary.wall_s = time.perf_counter() - started
    (out / "summary.json").write_text(json.dumps(summary.to_json(), indent=1))
    return summary


def _install_signal_handlers(loop: asyncio.AbstractEventLoop, handler) -> list[int]:
    """SIGTERM and SIGINT call handler(name), where the loop allows it (the main thread)."""
    installed = []
    for signum in (signal.SIGTERM, signal.SIGINT):
        try:
            loop.add_signal_handler(signum, handler, signal.Signals(signum).name)
        except (NotImplementedError, RuntimeError, ValueError):
            continue  # not the main thread, or a platform without it: the default behaviour stays
        installed.append(signum)
    return installed


def run_corpus(
    corpus: str | Path | Sequence[str | Path],
    out: str | Path,
    *,
    vlm: VLMEndpoint | None = None,
    options: RunOptions | None = None,
) -> RunSummary:
    """Synchronous `run_corpus_async`, for scripts and offline jobs."""
    return asyncio.run(run_corpus_async(corpus, out, vlm=vlm, options=options))
