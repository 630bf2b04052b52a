import pytest
from hypothesis import given
from hypothesis import strategies as st

from egoloc_jax.pipeline.events import merge_confirmed, merge_transitions, pair_segments


def test_merge_keeps_lower_median_of_close_frames() -> None:
    assert merge_transitions([10, 11, 12, 30], merge_within=3) == [11, 30]
    assert merge_transitions([10, 11, 30, 31], merge_within=3) == [10, 30]
    assert merge_transitions([5, 5], merge_within=1) == [5]
    assert merge_transitions([5, 6], merge_within=1) == [5, 6]
    assert merge_transitions([], merge_within=4) == []


def test_one_interaction() -> None:
    tl = pair_segments([10], [25], num_frames=40)
    assert tl.segments == ((10, 25),)
    assert tl.contact == (10,) and tl.separation == (25,)


def test_several_interactions_any_input_order() -> None:
    tl = pair_segments([50, 10], [70, 25], num_frames=100)
    assert tl.segments == ((10, 25), (50, 70))


def test_missing_separation_closes_at_clip_end() -> None:
    assert pair_segments([10], [], num_frames=40).segments == ((10, 40),)


def test_clip_starting_in_contact() -> None:
    tl = pair_segments([], [7], num_frames=40)
    assert tl.segments == ((0, 7),)


def test_doubled_contact_keeps_the_earlier() -> None:
    tl = pair_segments([10, 20], [30], num_frames=40, merge_within=2)
    assert tl.segments == ((10, 30),)
    assert tl.dropped == (("contact", 20),)


def test_doubled_separation_keeps_the_earlier() -> None:
    tl = pair_segments([10], [20, 30], num_frames=40, merge_within=2)
    assert tl.segments == ((10, 20),)
    assert tl.dropped == (("separation", 30),)


def test_duplicates_from_neighbouring_minima_merge() -> None:
    tl = pair_segments([10, 11], [24, 25, 26], num_frames=40, merge_within=3)
    assert tl.segments == ((10, 25),)
    assert tl.dropped == ()


def test_out_of_range_frame_is_an_error() -> None:
    with pytest.raises(ValueError, match="outside"):
        pair_segments([40], [], num_frames=40)


@given(
    st.lists(st.integers(0, 199), max_size=8),
    st.lists(st.integers(0, 199), max_size=8),
    st.integers(0, 5),
)
def test_segments_are_ordered_disjoint_and_inside(contacts, separations, merge_within) -> None:
    tl = pair_segments(contacts, separations, num_frames=200, merge_within=merge_within)
    previous_end = 0
    for start, end in tl.segments:
        assert 0 <= start < end <= 200
        assert start >= previous_end
        previous_end = end
    assert list(tl.contact) == sorted(tl.contact)
    assert list(tl.separation) == sorted(tl.separation)


def test_keep_unpaired_reports_every_merged_transition_and_the_same_segments() -> None:
    # Contacts at 10 and 60 with the separation between them missed: "drop" loses the true
    # contact at 60 from the reported events; "keep" reports it and leaves the segments alone.
    contacts, separations = [10, 60, 61], [90]
    drop = pair_segments(contacts, separations, num_frames=100, merge_within=3)
    keep = pair_segments(contacts, separations, num_frames=100, merge_within=3, unpaired="keep")
    assert drop.contact == (10,) and keep.contact == (10, 60)
    assert keep.separation == drop.separation == (90,)
    assert keep.segments == drop.segments == ((10, 90),)
    assert keep.dropped == drop.dropped == (("contact", 60),)
    with pytest.raises(ValueError, match="unpaired"):
        pair_segments([], [], num_frames=10, unpaired="maybe")


@given(
    st.lists(st.integers(0, 199), max_size=8),
    st.lists(st.integers(0, 199), max_size=8),
    st.integers(1, 5),
)
def test_keep_unpaired_is_drop_plus_the_dropped(contacts, separations, merge_within) -> None:
    drop = pair_segments(contacts, separations, num_frames=200, merge_within=merge_within)
    keep = pair_segments(
        contacts, separations, num_frames=200, merge_within=merge_within, unpaired="keep"
    )
    assert keep.segments == drop.segments
    for kind, kept, dropped in (
        ("contact", keep.contact, drop.contact),
        ("separation", keep.separation, drop.separation),
    ):
        extra = sorted(set(kept) - set(dropped))
        assert set(dropped) <= set(kept) and list(kept) == sorted(kept)
        assert extra == sorted(f for k, f in drop.dropped if k == kind)


def test_confirmed_contact_outranks_an_earlier_unconfirmed_one() -> None:
    # A second-round answer at 3 (unchecked) and a checker-accepted contact at 10.
    tl = pair_segments(
        [3, 10], [20], num_frames=40, merge_within=2, contact_confirmed=[False, True]
    )
    assert tl.segments == ((10, 20),)
    assert tl.dropped == (("contact", 3),)


def test_unconfirmed_later_contact_is_dropped_as_before() -> None:
    tl = pair_segments(
        [3, 10], [20], num_frames=40, merge_within=2, contact_confirmed=[True, False]
    )
    assert tl.segments == ((3, 20),)
    assert tl.dropped == (("contact", 10),)


def test_confirmed_later_separation_moves_the_segment_end() -> None:
    tl = pair_segments(
        [5], [9, 17], num_frames=40, merge_within=2, separation_confirmed=[False, True]
    )
    assert tl.segments == ((5, 17),)
    assert tl.separation == (17,)
    assert tl.dropped == (("separation", 9),)


def test_equal_confirmation_keeps_the_earlier() -> None:
    for marks in ([True, True], [False, False]):
        tl = pair_segments([10], [20, 30], num_frames=40, separation_confirmed=marks)
        assert tl.segments == ((10, 20),)


def test_merged_group_stands_at_its_confirmed_members() -> None:
    assert merge_confirmed([10, 11, 12], [False, False, True], merge_within=3) == [(12, True)]
    assert merge_confirmed([10, 11, 12], None, merge_within=3) == [(11, True)]
    assert merge_confirmed([10, 11], [False, False], merge_within=3) == [(10, False)]
    with pytest.raises(ValueError, match="confirmation marks"):
        merge_confirmed([10, 11], [True], merge_within=3)


@given(
    st.lists(st.tuples(st.integers(0, 199), st.booleans()), max_size=8),
    st.lists(st.tuples(st.integers(0, 199), st.booleans()), max_size=8),
    st.integers(0, 5),
)
def test_confirmed_pairing_keeps_segments_ordered_and_events_consistent(
    contacts, separations, merge_within
) -> None:
    tl = pair_segments(
        [f for f, _ in contacts],
        [f for f, _ in separations],
        num_frames=200,
        merge_within=merge_within,
        contact_confirmed=[c for _, c in contacts],
        separation_confirmed=[c for _, c in separations],
    )
    previous_end = 0
    for start, end in tl.segments:
        assert 0 <= start < end <= 200
        assert start >= previous_end
        previous_end = end
    starts = {s for s, _ in tl.segments}
    ends = {e for _, e in tl.segments}
    assert set(tl.contact) <= starts
    assert set(tl.separation) <= ends
    # With every mark equal the rule is the unmarked one.
    if len({c for _, c in contacts + separations}) <= 1:
        plain = pair_segments(
            [f for f, _ in contacts],
            [f for f, _ in separations],
            num_frames=200,
            merge_within=merge_within,
        )
        assert plain.segments == tl.segments


def test_prefer_later_decides_each_doubled_event_and_sees_its_frames() -> None:
    asked = []

    def later(kind, earlier, later_frame, earlier_sure, later_sure):
        asked.append((kind, earlier, later_frame, earlier_sure, later_sure))
        return True

    tl = pair_segments(
        [5, 9],
        [20, 26],
        num_frames=40,
        contact_confirmed=[True, False],
        prefer_later=later,
    )
    assert asked == [("contact", 5, 9, True, False), ("separation", 20, 26, True, True)]
    assert tl.segments == ((9, 26),)
    assert tl.dropped == (("contact", 5), ("separation", 20))


def test_prefer_later_is_not_asked_without_a_doubled_event() -> None:
    def never(*args):
        raise AssertionError(f"asked about {args}")

    tl = pair_segments([3, 30], [12, 40], num_frames=50, prefer_later=never)
    assert tl.segments == ((3, 12), (30, 40))
