"""The state machine's logic, with a scripted judge that answers from a known in-contact timeline."""

import asyncio

import numpy as np
import pytest

from egoloc_jax.evaluation.efficiency import longest_chain
from egoloc_jax.pipeline.config import MethodConfig
from egoloc_jax.pipeline.localize import AnchorPool, Exchange, localize_minima


class ScriptedRoles:
    """A judge that sees the true in-contact flags; `wrong_first_round` makes round 1 miss by one."""

    def __init__(self, in_contact: np.ndarray, *, wrong_first_round: bool = False) -> None:
        self.in_contact = in_contact
        self.wrong_first_round = wrong_first_round
        self.log: list[tuple[str, dict]] = []

    def _state(self, frame: int) -> bool:
        return bool(self.in_contact[frame])

    async def discriminate(self, *, minimum: int, anchor: int, window):
        first, last = self._state(window.first), self._state(window.last)
        answer = (
            "contact"
            if (not first and last)
            else "separation"
            if (first and not last)
            else "neither"
        )
        self.log.append(("discriminator", {"anchor": anchor}))
        return answer, Exchange("discriminator", minimum, anchor, window.frames, answer)

    def _true_tile(self, window, transition: str) -> int:
        want = transition == "contact"
        frames = window.frames
        for k in range(1, len(frames)):
            if self._state(frames[k]) == want and self._state(frames[k - 1]) != want:
                return k + 1
        return 1

    async def localize(self, *, minimum, anchor, window, transition, round_index, rejected_tile):
        tile = self._true_tile(window, transition)
        if self.wrong_first_round and round_index == 1:
            tile = 1 if tile != 1 else 2
        self.log.append(("localizer", {"round": round_index, "rejected": rejected_tile}))
        return tile, Exchange("localizer", minimum, anchor, window.frames, tile)

    async def check(self, *, minimum, anchor, frame, transition):
        ok = self._state(frame) == (transition == "contact") and (
            frame == 0 or self._state(frame - 1) != self._state(frame)
        )
        self.log.append(("checker", {"frame": frame}))
        return ok, Exchange("checker", minimum, anchor, (frame,), "yes" if ok else "no")


def first_available(m: int, attempt: int, weights: np.ndarray, available: np.ndarray) -> int:
    return int(np.flatnonzero(available)[np.argmax(weights[available])])


def contact_timeline(num_frames: int, contact: int, separation: int) -> np.ndarray:
    flags = np.zeros(num_frames, dtype=bool)
    flags[contact:separation] = True
    return flags


async def test_perfect_judge_finds_both_events() -> None:
    flags = contact_timeline(30, 10, 20)
    pools = [
        AnchorPool(frames=(8, 9, 10, 11, 12), weights=(0.1, 0.2, 0.4, 0.2, 0.1)),
        AnchorPool(frames=(18, 19, 20, 21, 22), weights=(0.1, 0.2, 0.4, 0.2, 0.1)),
    ]
    roles = ScriptedRoles(flags)
    result = await localize_minima(
        pools, roles, first_available, num_frames=30, fps=5.0, config=MethodConfig()
    )
    assert result.timeline.segments == ((10, 20),)
    assert [c.role for c in result.calls] == ["discriminator", "localizer", "checker"] * 2


async def test_neither_resamples_from_the_same_minimum() -> None:
    flags = contact_timeline(30, 10, 20)
    # The heaviest candidate (frame 2) shows no change; the next one (frame 9) does.
    pools = [AnchorPool(frames=(2, 9), weights=(0.7, 0.3))]
    roles = ScriptedRoles(flags)
    result = await localize_minima(
        pools, roles, first_available, num_frames=30, fps=5.0, config=MethodConfig()
    )
    assert [c.anchor for c in result.calls if c.role == "discriminator"] == [2, 9]
    assert result.timeline.contact == (10,)


async def test_rejection_triggers_second_round_with_negative_example() -> None:
    flags = contact_timeline(30, 10, 20)
    pools = [AnchorPool(frames=(10,), weights=(1.0,))]
    roles = ScriptedRoles(flags, wrong_first_round=True)
    result = await localize_minima(
        pools, roles, first_available, num_frames=30, fps=5.0, config=MethodConfig()
    )
    rounds = [info for role, info in roles.log if role == "localizer"]
    assert rounds == [{"round": 1, "rejected": None}, {"round": 2, "rejected": 1}]
    assert result.timeline.contact == (10,)


@pytest.mark.parametrize(
    ("feedback", "localizer_calls", "checker_calls", "contact"),
    [("none", 1, 0, (9,)), ("check", 2, 1, (10,)), ("check+icl", 2, 1, (10,))],
)
async def test_feedback_ablation_modes(feedback, localizer_calls, checker_calls, contact) -> None:
    flags = contact_timeline(30, 10, 20)
    pools = [AnchorPool(frames=(10,), weights=(1.0,))]
    roles = ScriptedRoles(flags, wrong_first_round=True)
    result = await localize_minima(
        pools,
        roles,
        first_available,
        num_frames=30,
        fps=5.0,
        config=MethodConfig(feedback=feedback),
    )
    assert sum(c.role == "localizer" for c in result.calls) == localizer_calls
    assert sum(c.role == "checker" for c in result.calls) == checker_calls
    assert result.timeline.contact == contact
    second = [info for role, info in roles.log if role == "localizer" and info["round"] == 2]
    if feedback == "check":
        assert second == [{"round": 2, "rejected": None}]


async def test_sampler_returning_excluded_candidate_is_an_error() -> None:
    pools = [AnchorPool(frames=(1, 2), weights=(0.5, 0.5))]

    def bad(m, attempt, weights, available):
        return 0

    roles = ScriptedRoles(np.zeros(30, dtype=bool))
    with pytest.raises(RuntimeError, match="excluded"):
        await localize_minima(pools, roles, bad, num_frames=30, fps=5.0, config=MethodConfig())


async def test_window_stride_spaces_the_frames_at_a_high_frame_rate() -> None:
    # 30 fps: the contact at 100 is 5 frames after the anchor, outside the consecutive window
    # (99..102), so a perfect judge sees no change there; a 0.2 s stride (6 frames: 94..112)
    # straddles it. The localizer's tile (106) is the first frame after it, so the contact lies in
    # 101..106, and the reported frame is the middle of that span; the checker saw frame 106.
    flags = contact_timeline(300, 105, 300)
    pools = [AnchorPool(frames=(100,), weights=(1.0,))]
    plain = await localize_minima(
        pools,
        ScriptedRoles(flags),
        first_available,
        num_frames=300,
        fps=30.0,
        config=MethodConfig(),
    )
    assert plain.raw_contact == () and plain.calls[0].frames == (99, 100, 101, 102)
    strided = await localize_minima(
        pools,
        ScriptedRoles(flags),
        first_available,
        num_frames=300,
        fps=30.0,
        config=MethodConfig(window_stride_s=0.2),
    )
    assert strided.calls[0].frames == (94, 100, 106, 112)
    assert strided.raw_contact == (103,)
    assert [c.frames for c in strided.calls if c.role == "checker"] == [(106,)]


def test_window_stride_keeps_5_fps_consecutive() -> None:
    config = MethodConfig(window_stride_s=0.2)
    assert config.window_stride(5.0) == 1 and config.window_stride(30.0) == 6
    assert MethodConfig().window_stride(30.0) == 1
    assert "stride=0.2s" in config.name
    with pytest.raises(ValueError, match="window_stride_s"):
        MethodConfig(window_stride_s=-0.1)


async def test_unpaired_keep_reports_a_contact_whose_separation_was_missed() -> None:
    # Two grasps; the pools find both contacts and only the second separation.
    flags = contact_timeline(60, 10, 20) | contact_timeline(60, 35, 50)
    pools = [
        AnchorPool(frames=(9,), weights=(1.0,)),
        AnchorPool(frames=(34,), weights=(1.0,)),
        AnchorPool(frames=(49,), weights=(1.0,)),
    ]
    found = {}
    for unpaired in ("drop", "keep"):
        found[unpaired] = await localize_minima(
            pools,
            ScriptedRoles(flags),
            first_available,
            num_frames=60,
            fps=5.0,
            config=MethodConfig(unpaired=unpaired),
        )
    assert found["drop"].raw_contact == found["keep"].raw_contact == (10, 35)
    # The doubled contact is decided midway (frame 22, the hand apart): the later one stands.
    assert found["drop"].doubled_checks == (("contact", 10, 35, 22, True),)
    assert found["drop"].timeline.contact == (35,)
    assert found["keep"].timeline.contact == (10, 35)
    assert found["keep"].timeline.segments == found["drop"].timeline.segments == ((35, 50),)


class ForcedRoles(ScriptedRoles):
    """Like ScriptedRoles, but `forced` scripts the discriminator's transition and the localizer's
    tile for each round, per minimum: {minimum: (transition, (tile_round_1, tile_round_2))}."""

    def __init__(self, in_contact, *, forced) -> None:
        super().__init__(in_contact)
        self.forced = forced

    async def discriminate(self, *, minimum: int, anchor: int, window):
        if minimum in self.forced:
            answer = self.forced[minimum][0]
            return answer, Exchange("discriminator", minimum, anchor, window.frames, answer)
        return await super().discriminate(minimum=minimum, anchor=anchor, window=window)

    async def localize(self, *, minimum, anchor, window, transition, round_index, rejected_tile):
        if minimum in self.forced:
            tile = self.forced[minimum][1][round_index - 1]
            return tile, Exchange("localizer", minimum, anchor, window.frames, tile)
        return await super().localize(
            minimum=minimum,
            anchor=anchor,
            window=window,
            transition=transition,
            round_index=round_index,
            rejected_tile=rejected_tile,
        )


def spurious_first_contact(in_contact) -> ForcedRoles:
    """The first minimum's window (frames 2 to 5, all apart) is seen as a contact and localized at
    its first tile: the checker rejects it, and the second round's unchecked answer is a false
    contact at frame 3."""
    return ForcedRoles(in_contact, forced={0: ("contact", (1, 2))})


async def test_checked_contact_outranks_an_unchecked_second_round_one() -> None:
    flags = contact_timeline(30, 10, 20)
    pools = [
        AnchorPool(frames=(3,), weights=(1.0,)),
        AnchorPool(frames=(10,), weights=(1.0,)),
        AnchorPool(frames=(20,), weights=(1.0,)),
    ]
    result = await localize_minima(
        pools,
        spurious_first_contact(flags),
        first_available,
        num_frames=30,
        fps=5.0,
        config=MethodConfig(),
    )
    assert result.raw_contact == (3, 10)
    assert result.raw_contact_confirmed == (False, True)
    assert result.raw_separation_confirmed == (True,)
    # The earlier, unchecked contact used to stand; the checked one does now.
    assert result.timeline.segments == ((10, 20),)
    assert result.timeline.dropped == (("contact", 3),)


class FooledCheckerRoles(ForcedRoles):
    """The checker reads the state of the frame alone, as the real one does, except on `fooled`
    frames, where it says yes; `forced` scripts (transition, tile) per minimum, both rounds."""

    def __init__(self, in_contact, *, forced, fooled) -> None:
        super().__init__(
            in_contact, forced={m: (kind, (tile, tile)) for m, (kind, tile) in forced.items()}
        )
        self.fooled = set(fooled)

    async def check(self, *, minimum, anchor, frame, transition):
        ok = frame in self.fooled or self._state(frame) == (transition == "contact")
        self.log.append(("checker", {"frame": frame, "transition": transition}))
        return ok, Exchange("checker", minimum, anchor, (frame,), "yes" if ok else "no")


async def test_doubled_separation_is_decided_by_the_state_midway() -> None:
    # In contact on frames 8..19. Minimum 1's window (13..16, all in contact) is misread as a
    # separation at frame 14, and the checker is fooled there: two confirmed separations.
    flags = contact_timeline(30, 8, 20)
    pools = [AnchorPool(frames=(a,), weights=(1.0,)) for a in (8, 14, 20)]
    found = {}
    for doubled in ("check", "order"):
        roles = FooledCheckerRoles(flags, forced={1: ("separation", 2)}, fooled={14})
        found[doubled] = await localize_minima(
            pools,
            roles,
            first_available,
            num_frames=30,
            fps=5.0,
            config=MethodConfig(doubled=doubled),
        )
        found[doubled + "_log"] = roles.log
    check, order = found["check"], found["order"]
    assert check.raw_separation == order.raw_separation == (14, 20)
    assert check.raw_separation_confirmed == (True, True)
    # By order the earlier stands; the checker, shown frame 17 (in contact), says the later.
    assert order.timeline.segments == ((8, 14),) and order.doubled_checks == ()
    assert check.timeline.segments == ((8, 20),)
    assert check.timeline.dropped == (("separation", 14),)
    assert check.doubled_checks == (("separation", 14, 20, 17, True),)
    assert found["check_log"][-1] == ("checker", {"frame": 17, "transition": "separation"})
    assert len(check.calls) == len(order.calls) + 1
    assert check.calls[-1].frames == (17,) and check.calls[-1].minimum == -1


async def test_doubled_contact_keeps_the_earlier_when_the_hand_touches_midway() -> None:
    # A false contact at frame 14, after the true one at 8: frame 11 shows the hand touching.
    flags = contact_timeline(30, 8, 20)
    pools = [AnchorPool(frames=(a,), weights=(1.0,)) for a in (8, 14, 20)]
    result = await localize_minima(
        pools,
        FooledCheckerRoles(flags, forced={1: ("contact", 2)}, fooled={14}),
        first_available,
        num_frames=30,
        fps=5.0,
        config=MethodConfig(),
    )
    assert result.raw_contact == (8, 14)
    assert result.doubled_checks == (("contact", 8, 14, 11, False),)
    assert result.timeline.segments == ((8, 20),)


async def test_no_doubled_check_without_the_checker() -> None:
    flags = contact_timeline(30, 8, 20)
    pools = [AnchorPool(frames=(a,), weights=(1.0,)) for a in (8, 14, 20)]
    roles = FooledCheckerRoles(flags, forced={1: ("separation", 2)}, fooled={14})
    result = await localize_minima(
        pools, roles, first_available, num_frames=30, fps=5.0, config=MethodConfig(feedback="none")
    )
    assert result.doubled_checks == ()
    assert not any(role == "checker" for role, _ in roles.log)
    assert result.timeline.segments == ((8, 14),)


def test_doubled_option_is_checked_and_named() -> None:
    assert MethodConfig().doubled == "check"
    assert "doubled=order" in MethodConfig(doubled="order").name
    with pytest.raises(ValueError, match="doubled"):
        MethodConfig(doubled="later")


class GatedRoles(ScriptedRoles):
    """Each discriminator call waits until every minimum has one in flight (a loop that ran the
    minima one after another would never get there), then answers after a delay chosen per
    minimum, so that the minima finish out of order."""

    def __init__(self, in_contact: np.ndarray, minima: int, delay_s: dict[int, float]) -> None:
        super().__init__(in_contact)
        self.minima = minima
        self.delay_s = delay_s
        self.started: set[int] = set()
        self.all_started = asyncio.Event()

    async def discriminate(self, *, minimum: int, anchor: int, window):
        self.started.add(minimum)
        if len(self.started) == self.minima:
            self.all_started.set()
        await self.all_started.wait()
        await asyncio.sleep(self.delay_s.get(minimum, 0.0))
        return await super().discriminate(minimum=minimum, anchor=anchor, window=window)


def three_pools() -> list[AnchorPool]:
    weights = (0.1, 0.2, 0.4, 0.2, 0.1)
    return [
        AnchorPool(frames=(8, 9, 10, 11, 12), weights=weights),
        AnchorPool(frames=(18, 19, 20, 21, 22), weights=weights),
        AnchorPool(frames=(25, 26, 27, 28, 29), weights=weights),  # no event: five "neither"
    ]


async def test_minima_run_concurrently_and_report_in_minimum_order() -> None:
    flags = contact_timeline(32, 10, 20)
    sequential = await localize_minima(
        three_pools(),
        ScriptedRoles(flags),
        first_available,
        num_frames=32,
        fps=5.0,
        config=MethodConfig(),
    )
    for delays in ({0: 0.05, 1: 0.0, 2: 0.0}, {0: 0.0, 1: 0.05, 2: 0.02}):
        gated = GatedRoles(flags, minima=3, delay_s=delays)
        result = await asyncio.wait_for(
            localize_minima(
                three_pools(),
                gated,
                first_available,
                num_frames=32,
                fps=5.0,
                config=MethodConfig(),
            ),
            timeout=10,
        )
        assert gated.all_started.is_set()
        assert result == sequential
    assert [c.minimum for c in sequential.calls] == [0, 0, 0, 1, 1, 1, 2, 2, 2, 2, 2]
    # What the clip waits for: the event-less minimum's five calls, not all eleven.
    assert longest_chain([c.to_json() for c in sequential.calls]) == 5
    assert sequential.timeline.segments == ((10, 20),)


class StopOnMinimum(ScriptedRoles):
    """Minimum 1 fails at once; every other minimum's call hangs until it is cancelled."""

    class Stop(Exception):
        pass

    def __init__(self, in_contact: np.ndarray) -> None:
        super().__init__(in_contact)
        self.cancelled: list[int] = []

    async def discriminate(self, *, minimum: int, anchor: int, window):
        if minimum == 1:
            raise self.Stop("the run is stopping")
        try:
            await asyncio.Event().wait()
        except asyncio.CancelledError:
            self.cancelled.append(minimum)
            raise
        raise AssertionError("unreachable")


async def test_a_failing_minimum_cancels_the_others_and_is_raised_as_itself() -> None:
    roles = StopOnMinimum(contact_timeline(32, 10, 20))
    with pytest.raises(StopOnMinimum.Stop, match="stopping"):
        await asyncio.wait_for(
            localize_minima(
                three_pools(),
                roles,
                first_available,
                num_frames=32,
                fps=5.0,
                config=MethodConfig(),
            ),
            timeout=10,
        )
    assert sorted(roles.cancelled) == [0, 2]
