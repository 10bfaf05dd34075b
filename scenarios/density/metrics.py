"""What a density run measures, step by step, from plain data (snapshots, the controller's outcome,
its footprint contacts, SUMO's contacts and the followers' states): no SUMO calls here, so it is
tested on constructed cases.

Definitions (docs/traffic-experiments.md, "Density metrics", repeats them):
- An encounter is an AV-pedestrian pair whose true sphere TTC (the paper's model, true positions and
  velocities) falls to `ttc_max_s` (the braking threshold, 10 s) or below while the AV moves and
  the pedestrian is on the carriageway: the pairs where braking could matter. (The spheres measure
  3.75 m together, so a pass at that distance is a near-zero TTC; from the sidewalk, every AV in the
  outside lane would make one.)
- A conflict is an encounter whose smallest true TTC is at or under `conflict_ttc_s` (1.5 s).
- A contact is an overlap of a vehicle's footprint and a pedestrian's (our geometry,
  v2v_controller.collision, every step, every vehicle read near a pedestrian); each pair counts
  once, by its first step of contact. An AV-pedestrian contact that begins while the AV moves
  (above `MOVING_MPS`) is a collision; its impact speed is the AV's speed then. One that begins
  with the AV at rest (the scripted pedestrians do not stop for a car standing on the crossing)
  is counted apart, as a standstill contact, even if the AV moves off while they still touch.
  Human-driven vehicles' contacts are counted apart too (`human_ped_contacts`, of which
  `human_ped_collisions` began with the vehicle moving). SUMO's own contact report is a
  cross-check: `sumo_disagreements` counts the vehicle-pedestrian pairs that one of the two found
  in contact and the other did not.
- Detection lead time: for an encounter, the AV's first own detection of the pedestrian minus its
  first V2V message about it (positive: V2V told it earlier).
- Braking, per AV that braked: its peak deceleration and peak jerk (an AV's largest deceleration,
  and its largest change of SUMO's acceleration over one step, over the run: "peak" always means
  one AV's largest value) and the time it spent decelerating above 4 m/s^2. The row gives, over
  the run's braking AVs, the largest peak (`peak_decel_max_mps2`, `peak_jerk_max_mps3`), the mean
  peak (`peak_decel_mean_mps2`) and the mean time above 4 m/s^2 (`hard_braking_mean_s`).
- Secondary risk, per braking episode (from an AV's first brake decision until `follow_window_s`
  after it hands back to SUMO): its follower's smallest gap, smallest car-following TTC and largest
  DRAC (v2v_controller.surrogate); a rear-end conflict if TTC <= rear_ttc_s or DRAC > rear_drac_mps2.
  The largest DRAC is over the episodes without contact (DRAC is infinite at contact); contacts
  are counted as `follower_contacts`.
- Insertion: vehicles SUMO inserted and how late (a realised flow below the planned one shows as
  delays).
- Rear-end collisions: SUMO's vehicle-vehicle contacts (each pair once), and those where an AV is hit.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from v2v_controller.collision import MOVING_MPS, Contact, footprint_clearance_many_m
from v2v_controller.controller import INFO_V2V, AVDecision
from v2v_controller.cosim import StepOutcome
from v2v_controller.surrogate import BrakingEpisodes, Episode
from v2v_controller.ttc import NO_TTC_S, OverlapRule, time_to_collision_many
from v2v_controller.world import PedestrianState, VehicleState

HARD_DECEL_MPS2 = 4.0
"""The deceleration above which braking counts as hard (time spent above it is reported)."""
_GAP_CHECK_M = 12.0  # footprint clearance is computed only for pairs whose centres are this close


@dataclass
class PairRecord:
    """One AV and one pedestrian over the run."""

    av_id: str
    ped_id: str
    encounter_s: float = math.nan
    min_ttc_s: float = math.inf
    min_gap_m: float = math.inf
    collision_s: float = math.nan
    impact_speed_mps: float = math.nan
    standstill_contact: bool = False
    own_detection_s: float = math.nan
    v2v_first_s: float = math.nan
    sumo_contact_s: float = math.nan


@dataclass
class AVRecord:
    """One AV's braking over the run."""

    av_id: str
    peak_decel_mps2: float = 0.0
    peak_jerk_mps3: float = 0.0
    hard_braking_s: float = 0.0
    brake_steps: int = 0
    last_accel_mps2: float = math.nan
    last_seen_s: float = math.nan
    last_speed_mps: float = math.nan


@dataclass
class DensityMetrics:
    """Accumulates a density run's measures; `row()` and `events()` give the results."""

    av_ids: frozenset[str]
    ped_ids: frozenset[str]
    step_s: float
    ttc_max_s: float
    conflict_ttc_s: float
    av_radius_m: float
    ped_radius_m: float
    follow_window_s: float
    rear_ttc_s: float
    rear_drac_mps2: float
    pairs: dict[tuple[str, str], PairRecord] = field(default_factory=dict)
    avs: dict[str, AVRecord] = field(default_factory=dict)
    braking: BrakingEpisodes = field(init=False)
    """The braking episodes and their followers (v2v_controller.surrogate)."""
    vehicle_contacts: set[tuple[str, str]] = field(default_factory=set)
    ped_contacts: dict[tuple[str, str], Contact] = field(default_factory=dict)
    """Every vehicle-pedestrian pair's first footprint contact, by (vehicle id, pedestrian id)."""
    sumo_ped_contacts: set[tuple[str, str]] = field(default_factory=set)
    """The vehicle-pedestrian pairs SUMO reported in contact (the cross-check)."""
    roles: dict[str, str] = field(default_factory=dict)
    """Each planned vehicle's role (av, equipped, plain): contacts of other bodies are not counted."""
    v2v_ages_s: list[float] = field(default_factory=list)
    seen_vehicles: set[str] = field(default_factory=set)
    max_vehicles: int = 0
    peds_crossed: set[str] = field(default_factory=set)
    kerb_y_m: tuple[float, float] = (-math.inf, math.inf)
    overlap: OverlapRule = "tau_plus"
    av_radius_rule: str = "fixed"
    departed: int = 0
    depart_delays_s: list[float] = field(default_factory=list)

    def _pair(self, av_id: str, ped_id: str) -> PairRecord:
        key = (av_id, ped_id)
        record = self.pairs.get(key)
        if record is None:
            record = self.pairs[key] = PairRecord(av_id, ped_id)
        return record

    def observe(
        self,
        time_s: float,
        vehicles: Iterable[VehicleState],
        pedestrians: tuple[PedestrianState, ...],
        outcome: StepOutcome,
        present_count: int,
    ) -> None:
        """One step: the AVs' true states (with speed and acceleration), the pedestrians, and what
        the controller side sensed, received and decided. `present_count`: vehicles in the network.
        """
        self.max_vehicles = max(self.max_vehicles, present_count)
        avs = [v for v in vehicles if v.vehicle_id in self.av_ids]
        self._braking_stats(time_s, avs)
        for ped in pedestrians:
            self.peds_crossed.add(ped.ped_id)
        if avs and pedestrians:
            self._pair_stats(time_s, avs, pedestrians)
        for av_id, detections in outcome.detections.items():
            if av_id in self.av_ids:
                for detection in detections:
                    record = self._pair(av_id, detection.object_id)
                    if math.isnan(record.own_detection_s):
                        record.own_detection_s = time_s
        for av_id, messages in outcome.delivered.items():
            for message in messages:
                record = self._pair(av_id, message.payload.object_id)
                if math.isnan(record.v2v_first_s):
                    record.v2v_first_s = time_s
        for decision in outcome.decisions.values():
            if decision.brake_decision and decision.info_source == INFO_V2V:
                self.v2v_ages_s.append(decision.info_age_s)

    def _braking_stats(self, time_s: float, avs: list[VehicleState]) -> None:
        for av in avs:
            record = self.avs.get(av.vehicle_id)
            if record is None:
                record = self.avs[av.vehicle_id] = AVRecord(av.vehicle_id)
            record.last_speed_mps = av.speed_mps
            accel = av.accel_mps2
            if not math.isfinite(accel):
                continue
            record.peak_decel_mps2 = max(record.peak_decel_mps2, -accel)
            if -accel > HARD_DECEL_MPS2:
                record.hard_braking_s += self.step_s
            consecutive = abs(time_s - self.step_s - record.last_seen_s) < 1e-6
            if consecutive and math.isfinite(record.last_accel_mps2):
                jerk = abs(accel - record.last_accel_mps2) / self.step_s
                record.peak_jerk_mps3 = max(record.peak_jerk_mps3, jerk)
            record.last_accel_mps2 = accel
            record.last_seen_s = time_s

    def _pair_stats(self, time_s: float, avs: list[VehicleState], peds: tuple[PedestrianState, ...]) -> None:
        n, m = len(avs), len(peds)
        centres = np.array([av.centre for av in avs], dtype=float)
        velocities = np.array([av.velocity for av in avs], dtype=float)
        speeds = np.array([av.speed_mps for av in avs], dtype=float)
        ped_xy = np.array([(p.x_m, p.y_m) for p in peds], dtype=float)
        ped_v = np.array([(p.vx_mps, p.vy_mps) for p in peds], dtype=float)
        x_av = np.repeat(centres, m, axis=0)
        v_av = np.repeat(velocities, m, axis=0)
        x_ped = np.tile(ped_xy, (n, 1))
        v_ped = np.tile(ped_v, (n, 1))
        if self.av_radius_rule == "half_length":
            radii: float | np.ndarray = np.repeat([av.length_m / 2.0 for av in avs], m)
        else:
            radii = self.av_radius_m
        ttc = time_to_collision_many(x_av, v_av, x_ped, v_ped, radii, self.ped_radius_m, self.overlap)
        moving = np.repeat(speeds > MOVING_MPS, m)
        # Only a pedestrian on the carriageway (between the kerbs) counts: the spheres (3.75 m
        # together) would make every AV passing one still on the sidewalk a near-zero TTC.
        on_road = (x_ped[:, 1] >= self.kerb_y_m[0]) & (x_ped[:, 1] <= self.kerb_y_m[1])
        relevant = moving & on_road & (ttc <= self.ttc_max_s) & (ttc < NO_TTC_S)
        for k in np.flatnonzero(relevant):
            av, ped = avs[k // m], peds[k % m]
            record = self._pair(av.vehicle_id, ped.ped_id)
            if math.isnan(record.encounter_s):
                record.encounter_s = time_s
            record.min_ttc_s = min(record.min_ttc_s, float(ttc[k]))
        distance = np.hypot(*(x_ped - x_av).T)
        near = np.flatnonzero(distance < _GAP_CHECK_M)
        if near.size:
            heading = np.array([avs[k // m].heading_deg for k in near])
            fronts = np.array([(avs[k // m].x_m, avs[k // m].y_m) for k in near], dtype=float)
            gaps = footprint_clearance_many_m(
                (fronts[:, 0], fronts[:, 1]),
                heading,
                (
                    np.array([avs[k // m].length_m for k in near]),
                    np.array([avs[k // m].width_m for k in near]),
                ),
                (x_ped[near, 0], x_ped[near, 1]),
                np.array([peds[k % m].heading_deg for k in near]),
                (
                    np.array([peds[k % m].length_m for k in near]),
                    np.array([peds[k % m].width_m for k in near]),
                ),
            )
            for k, gap in zip(near, gaps, strict=True):
                record = self._pair(avs[k // m].vehicle_id, peds[k % m].ped_id)
                record.min_gap_m = min(record.min_gap_m, float(gap))

    def footprint_contacts(self, contacts: Iterable[Contact]) -> None:
        """The footprint contacts that began in the last step (StepOutcome.contacts, with every
        vehicle's speed known): the collisions of record. A pair counts by its first contact.
        """
        for contact in contacts:
            key = (contact.vehicle_id, contact.ped_id)
            if key in self.ped_contacts or contact.ped_id not in self.ped_ids:
                continue
            if contact.vehicle_id not in self.roles:
                continue  # a parked car, which no pedestrian path reaches
            self.ped_contacts[key] = contact
            if contact.vehicle_id not in self.av_ids:
                continue
            record = self._pair(contact.vehicle_id, contact.ped_id)
            if contact.moving:
                record.collision_s = contact.time_s
                record.impact_speed_mps = contact.speed_mps
            else:
                record.standstill_contact = True

    def sumo_contacts(self, time_s: float, contacts: Iterable[tuple[str, str]]) -> None:
        """SUMO's contacts of the last step, (collider, victim): vehicle-vehicle contacts are the
        rear-end collisions; vehicle-pedestrian ones are kept as the cross-check of our own.
        """
        for collider, victim in contacts:
            ped = victim if victim in self.ped_ids else collider if collider in self.ped_ids else None
            if ped is None:
                self.vehicle_contacts.add((collider, victim))
                continue
            vehicle = collider if ped == victim else victim
            self.sumo_ped_contacts.add((vehicle, ped))
            if vehicle in self.av_ids:
                record = self._pair(vehicle, ped)
                if math.isnan(record.sumo_contact_s):
                    record.sumo_contact_s = time_s

    def departures(self, departed: Iterable[tuple[str, float]]) -> None:
        """Vehicles SUMO inserted in the last step, with their insertion delay (s)."""
        for _, delay_s in departed:
            self.departed += 1
            self.depart_delays_s.append(delay_s)

    def __post_init__(self) -> None:
        self.braking = BrakingEpisodes(self.follow_window_s)

    @property
    def episodes(self) -> list[Episode]:
        return self.braking.episodes

    def brake_started(self, av_id: str, time_s: float) -> None:
        """The AV's controller took over (first brake decision of an episode)."""
        self.braking.start(av_id, time_s)

    def brake_released(self, av_id: str, time_s: float) -> None:
        """The AV was handed back to SUMO."""
        self.braking.release(av_id, time_s)

    def watched_leaders(self, time_s: float) -> list[str]:
        """AVs whose follower is to be read this step (closing the episodes whose window is over)."""
        return self.braking.watched(time_s)

    def follower(
        self, av_id: str, follower_id: str, gap_m: float, follower_speed_mps: float, av_speed_mps: float
    ) -> None:
        """One step of a watched AV's follower (bumper-to-bumper gap in m, speeds in m/s)."""
        self.braking.observe(av_id, follower_id, gap_m, follower_speed_mps, av_speed_mps)

    def brake_decision_steps(self, decisions: dict[str, AVDecision]) -> None:
        """Count the steps with a brake decision, per AV."""
        for av_id, decision in decisions.items():
            if decision.brake_decision and av_id in self.avs:
                self.avs[av_id].brake_steps += 1

    # Results ------------------------------------------------------------------------------------

    def encounters(self) -> list[PairRecord]:
        """The pairs that were encounters (or collided: a collision is always an encounter)."""
        return [
            r for r in self.pairs.values() if not math.isnan(r.encounter_s) or not math.isnan(r.collision_s)
        ]

    def row(self) -> dict[str, Any]:
        """The run's measures (the density columns of the summary row)."""
        encounters = self.encounters()
        collided = [r for r in encounters if not math.isnan(r.collision_s)]
        conflicts = [r for r in encounters if r.min_ttc_s <= self.conflict_ttc_s]
        leads = [
            r.own_detection_s - r.v2v_first_s
            for r in encounters
            if not math.isnan(r.own_detection_s) and not math.isnan(r.v2v_first_s)
        ]
        informed = [r for r in encounters if not math.isnan(r.v2v_first_s)]
        v2v_first = [
            r for r in informed if math.isnan(r.own_detection_s) or r.v2v_first_s < r.own_detection_s
        ]
        braking = [a for a in self.avs.values() if a.brake_steps > 0]
        watches = [e.watch for e in self.episodes]
        followed = [w for w in watches if w.samples > 0]
        rear_conflicts = [w for w in followed if w.conflict(self.rear_ttc_s, self.rear_drac_mps2)]
        impacts = [r.impact_speed_mps for r in collided if math.isfinite(r.impact_speed_mps)]
        av_hit = [pair for pair in self.vehicle_contacts if pair[1] in self.av_ids]
        human = [c for key, c in self.ped_contacts.items() if key[0] not in self.av_ids]
        sumo_av = {pair for pair in self.sumo_ped_contacts if pair[0] in self.av_ids}
        disagreements = set(self.ped_contacts) ^ self.sumo_ped_contacts

        def _min(values: list[float]) -> float:
            finite = [v for v in values if math.isfinite(v)]
            return min(finite) if finite else math.nan

        def _max(values: list[float]) -> float:
            finite = [v for v in values if math.isfinite(v)]
            return max(finite) if finite else math.nan

        def _mean(values: list[float]) -> float:
            finite = [v for v in values if math.isfinite(v)]
            return float(np.mean(finite)) if finite else math.nan

        return {
            "avs_seen": len(self.avs),
            "max_vehicles": self.max_vehicles,
            "pedestrians": len(self.peds_crossed),
            "encounters": len(encounters),
            "conflicts": len(conflicts),
            "collisions": len(collided),
            "collision_rate": len(collided) / len(encounters) if encounters else math.nan,
            "conflict_rate": len(conflicts) / len(encounters) if encounters else math.nan,
            "standstill_contacts": sum(r.standstill_contact for r in self.pairs.values()),
            "impact_speed_mean_mps": _mean(impacts),
            "impact_speed_max_mps": _max(impacts),
            "min_ttc_s": _min([r.min_ttc_s for r in encounters]),
            "min_gap_m": _min([r.min_gap_m for r in encounters]),
            "lead_time_mean_s": _mean(leads),
            "v2v_first_share": len(v2v_first) / len(encounters) if encounters else math.nan,
            "v2v_first_encounters": len(v2v_first),
            "braking_avs": len(braking),
            "peak_decel_max_mps2": _max([a.peak_decel_mps2 for a in braking]),
            "peak_decel_mean_mps2": _mean([a.peak_decel_mps2 for a in braking]),
            "peak_jerk_max_mps3": _max([a.peak_jerk_mps3 for a in braking]),
            "hard_braking_mean_s": _mean([a.hard_braking_s for a in braking]),
            "brake_episodes": len(watches),
            "followed_episodes": len(followed),
            "follower_min_gap_m": _min([w.min_gap_m for w in followed]),
            "follower_min_ttc_s": _min([w.min_ttc_s for w in followed]),
            "follower_max_drac_mps2": _max([w.max_drac_mps2 for w in followed]),
            "follower_contacts": sum(w.min_gap_m <= 0.0 for w in followed),
            "rear_end_conflicts": len(rear_conflicts),
            "rear_end_conflict_rate": len(rear_conflicts) / len(followed) if followed else math.nan,
            "rear_end_collisions": len(self.vehicle_contacts),
            "av_rear_end_collisions": len(av_hit),
            "human_ped_contacts": len(human),
            "human_ped_collisions": sum(c.moving for c in human),
            "sumo_av_ped_contacts": len(sumo_av),
            "sumo_disagreements": len(disagreements),
            "v2v_age_mean_s": _mean(self.v2v_ages_s),
            "vehicles_departed": self.departed,
            "depart_delay_mean_s": _mean(self.depart_delays_s),
            "depart_delay_max_s": _max(self.depart_delays_s),
        }

    def events(self) -> list[dict[str, Any]]:
        """One row per encounter, per vehicle-pedestrian contact, per braking AV and per braking
        episode (kind: encounter, contact, av, episode): the run's detail table, saved as its series.
        """
        rows: list[dict[str, Any]] = []

        def first_s(r: PairRecord) -> float:
            return r.collision_s if math.isnan(r.encounter_s) else r.encounter_s

        for r in sorted(self.encounters(), key=lambda r: (first_s(r), r.av_id, r.ped_id)):
            rows.append(
                {
                    "kind": "encounter", "av_id": r.av_id, "other_id": r.ped_id, "t_s": r.encounter_s,
                    "min_ttc_s": r.min_ttc_s, "min_gap_m": r.min_gap_m, "collision_s": r.collision_s,
                    "impact_speed_mps": r.impact_speed_mps, "own_detection_s": r.own_detection_s,
                    "v2v_first_s": r.v2v_first_s, "sumo_collision": not math.isnan(r.sumo_contact_s),
                }
            )  # fmt: skip
        for (vehicle_id, ped_id), c in sorted(
            self.ped_contacts.items(), key=lambda item: (item[1].time_s, item[0])
        ):
            rows.append(
                {
                    "kind": "contact", "av_id": vehicle_id if vehicle_id in self.av_ids else "",
                    "other_id": ped_id, "t_s": c.time_s, "vehicle_id": vehicle_id,
                    "role": self.roles.get(vehicle_id, ""), "speed_mps": c.speed_mps, "moving": c.moving,
                    "sumo_collision": (vehicle_id, ped_id) in self.sumo_ped_contacts,
                }
            )  # fmt: skip
        for a in sorted(self.avs.values(), key=lambda a: a.av_id):
            if a.brake_steps:
                rows.append(
                    {
                        "kind": "av", "av_id": a.av_id, "peak_decel_mps2": a.peak_decel_mps2,
                        "peak_jerk_mps3": a.peak_jerk_mps3, "hard_braking_s": a.hard_braking_s,
                        "brake_steps": a.brake_steps,
                    }
                )  # fmt: skip
        for e in self.episodes:
            w = e.watch
            rows.append(
                {
                    "kind": "episode", "av_id": w.leader_id, "other_id": ",".join(w.follower_ids),
                    "t_s": w.start_s, "released_s": e.released_s, "follower_min_gap_m": w.min_gap_m,
                    "follower_min_ttc_s": w.min_ttc_s, "follower_max_drac_mps2": w.max_drac_mps2,
                    "samples": w.samples,
                    "rear_end_conflict": w.samples > 0 and w.conflict(self.rear_ttc_s, self.rear_drac_mps2),
                }
            )  # fmt: skip
        return rows
