"""The libsumo read path (getters and a numpy cull) reads exactly the vehicles SUMO's own context
subscriptions around the pedestrians return, with the same positions and headings (issue 27)."""

from __future__ import annotations

from typing import ClassVar

import pytest

import scenarios.density.run as density_run
from scenarios.bench.measure import density_bench_config
from scenarios.config import RunConfig
from scenarios.density.run import run_density
from scenarios.sumo.adapter import SumoOptions, SumoSession
from sumo_net import build_network
from v2v_controller.world import WorldSnapshot

pytestmark = pytest.mark.sumo  # runs real SUMO

_VEHICLE_DOMAIN, _POSITION, _ANGLE = 0xA4, 0x42, 0x43


class _ContextsBeside(SumoSession):
    """The session the density run uses, with SUMO's context subscription around each placed
    pedestrian as well (what the TraCI path reads), compared with the getter cull every step."""

    steps: ClassVar[list[tuple[set[str], set[str]]]] = []
    mismatched: ClassVar[list[tuple[str, object, object]]] = []

    def place_pedestrian(
        self, ped_id: str, lane_edge_id: str, x_m: float, y_m: float, heading_deg: float
    ) -> None:
        new = ped_id not in self._placed
        super().place_pedestrian(ped_id, lane_edge_id, x_m, y_m, heading_deg)
        if new:
            assert self._watch_radius_m is not None
            radius_m = self._watch_radius_m
            self.api.person.subscribeContext(ped_id, _VEHICLE_DOMAIN, radius_m, (_POSITION, _ANGLE))

    def snapshot(self) -> WorldSnapshot:
        snapshot = super().snapshot()
        if self._watch_radius_m is None:
            return snapshot
        near = self.api.person.getAllContextSubscriptionResults()
        expected: dict[str, dict[int, object]] = {}
        for found in near.values():
            expected.update(found)
        ids = set(self.api.vehicle.getIDList())
        watched = {vid for vid in self._watch_ids if vid in ids}
        got = {vehicle.vehicle_id: vehicle for vehicle in snapshot.vehicles}
        self.steps.append((set(expected) | watched, set(got)))
        for vid, values in expected.items():
            vehicle = got.get(vid)
            if vehicle is not None and ((vehicle.x_m, vehicle.y_m), vehicle.heading_deg) != (
                values[_POSITION],
                values[_ANGLE],
            ):
                self.mismatched.append((vid, values, vehicle))
        return snapshot


def test_the_getter_cull_reads_what_the_context_subscriptions_return(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(density_run, "SumoSession", _ContextsBeside)
    _ContextsBeside.steps.clear()
    _ContextsBeside.mismatched.clear()
    run_density(density_bench_config(250, 5, 100))
    steps = _ContextsBeside.steps
    assert len(steps) > 500
    differing = [k for k, (expected, got) in enumerate(steps) if expected != got]
    assert differing == []
    assert _ContextsBeside.mismatched == []
    # The check had something to compare: many steps with vehicles near walking pedestrians.
    assert sum(len(expected) > 20 for expected, _ in steps) > 200


def test_scenario_snapshot_refuses_the_region_read_around_placed_pedestrians(tmp_path) -> None:
    # scenario_snapshot reads every vehicle and SUMO's own persons: combined with the cull around
    # the scenario's placed pedestrians it would read only the watched vehicles, so it refuses.
    config = RunConfig()
    net = build_network(config.road, tmp_path)
    with SumoSession(net, "<routes/>", SumoOptions(step_length_s=0.02, seed=1)) as sim:
        sim.watch_near_pedestrians(100.0, ())
        with pytest.raises(RuntimeError, match="watch_near_pedestrians"):
            sim.scenario_snapshot(lambda lane: True)
