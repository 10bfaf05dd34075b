"""The run loop defers Python's young-generation collections while it steps, and gives the caller's
threshold back afterwards, also when runs overlap in threads or one fails."""

from __future__ import annotations

import gc
import threading
from collections.abc import Iterator

import pytest

from scenarios.config import RunConfig
from scenarios.loop import YOUNG_COLLECTION_THRESHOLD, fewer_young_collections
from scenarios.paper.run import run_paper_scene

pytestmark = pytest.mark.sumo  # one test runs the paper scene


@pytest.fixture
def caller_threshold() -> Iterator[tuple[int, int, int]]:
    saved = gc.get_threshold()
    gc.set_threshold(700, 10, 10)
    yield gc.get_threshold()
    gc.set_threshold(*saved)


def test_a_run_steps_with_fewer_collections_and_restores_the_threshold(
    caller_threshold: tuple[int, int, int],
) -> None:
    seen: list[tuple[int, int, int]] = []
    run_paper_scene(RunConfig(), observer=lambda *_: seen.append(gc.get_threshold()))
    assert seen and set(seen) == {(YOUNG_COLLECTION_THRESHOLD, 10, 10)}
    assert gc.get_threshold() == caller_threshold


def test_the_threshold_comes_back_after_a_failure_and_after_overlapping_loops(
    caller_threshold: tuple[int, int, int],
) -> None:
    with pytest.raises(RuntimeError), fewer_young_collections():
        assert gc.get_threshold()[0] == YOUNG_COLLECTION_THRESHOLD
        raise RuntimeError("a run failed")
    assert gc.get_threshold() == caller_threshold
    inside, release = threading.Barrier(2), threading.Event()
    during: list[int] = []

    def loop() -> None:
        with fewer_young_collections():
            inside.wait()
            release.wait()
            during.append(gc.get_threshold()[0])

    other = threading.Thread(target=loop)
    other.start()
    with fewer_young_collections():
        inside.wait()
    # This thread's loop ended while the other still runs: its threshold stays raised.
    assert gc.get_threshold()[0] == YOUNG_COLLECTION_THRESHOLD
    release.set()
    other.join()
    assert during == [YOUNG_COLLECTION_THRESHOLD]
    assert gc.get_threshold() == caller_threshold


def test_a_caller_with_a_higher_threshold_keeps_it(caller_threshold: tuple[int, int, int]) -> None:
    gc.set_threshold(50_000, 10, 10)
    with fewer_young_collections():
        assert gc.get_threshold()[0] == 50_000
    assert gc.get_threshold() == (50_000, 10, 10)


def test_automatic_collection_turned_off_stays_off(caller_threshold: tuple[int, int, int]) -> None:
    gc.set_threshold(0, 10, 10)
    with fewer_young_collections():
        assert gc.get_threshold()[0] == 0
    assert gc.get_threshold() == (0, 10, 10)
