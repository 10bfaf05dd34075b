"""Surrogate safety measures of car following: how close a follower comes to hitting its leader.

For a follower at bumper-to-bumper gap g (m) behind its leader, with speeds v_f and v_l (m/s):
- car-following TTC = g / (v_f - v_l) while the follower closes in (v_f > v_l), else none (inf);
- DRAC, the deceleration rate to avoid the crash = (v_f - v_l)^2 / (2 g) while closing, else 0
  (the constant deceleration that would bring the follower to the leader's speed exactly at contact,
  were the leader to keep its speed).
A gap at or under 0 is a contact: TTC 0 and DRAC infinite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


def following_ttc_s(gap_m: float, follower_speed_mps: float, leader_speed_mps: float) -> float:
    """Car-following TTC (s); math.inf when the follower is not closing in; 0 at contact."""
    if gap_m <= 0.0:
        return 0.0
    closing = follower_speed_mps - leader_speed_mps
    return gap_m / closing if closing > 0.0 else math.inf


def drac_mps2(gap_m: float, follower_speed_mps: float, leader_speed_mps: float) -> float:
    """Deceleration rate to avoid the crash (m/s^2); 0 when not closing in; inf at contact."""
    if gap_m <= 0.0:
        return math.inf
    closing = follower_speed_mps - leader_speed_mps
    return closing * closing / (2.0 * gap_m) if closing > 0.0 else 0.0


@dataclass
class FollowerWatch:
    """The worst moments of one braking episode seen from behind: the follower's smallest gap,
    smallest car-following TTC and largest DRAC, and who followed. Empty (inf, inf, 0) until a
    follower is seen.
    """

    leader_id: str
    start_s: float
    min_gap_m: float = math.inf
    min_ttc_s: float = math.inf
    max_drac_mps2: float = 0.0
    follower_ids: list[str] = field(default_factory=list)
    samples: int = 0

    def observe(
        self, follower_id: str, gap_m: float, follower_speed_mps: float, leader_speed_mps: float
    ) -> None:
        """One step's follower state (bumper-to-bumper gap in m, speeds in m/s)."""
        if follower_id not in self.follower_ids:
            self.follower_ids.append(follower_id)
        self.samples += 1
        self.min_gap_m = min(self.min_gap_m, gap_m)
        self.min_ttc_s = min(self.min_ttc_s, following_ttc_s(gap_m, follower_speed_mps, leader_speed_mps))
        self.max_drac_mps2 = max(self.max_drac_mps2, drac_mps2(gap_m, follower_speed_mps, leader_speed_mps))

    def conflict(self, ttc_threshold_s: float, drac_threshold_mps2: float) -> bool:
        """Whether the episode was a rear-end conflict: TTC at or under, or DRAC above, its threshold."""
        return self.min_ttc_s <= ttc_threshold_s or self.max_drac_mps2 > drac_threshold_mps2


@dataclass
class Episode:
    """A braking episode of one AV and what its follower did meanwhile; `released_s` NaN while the
    controller still commands the AV."""

    watch: FollowerWatch
    released_s: float = math.nan


@dataclass
class BrakingEpisodes:
    """The braking episodes of a run: one begins when the controller takes an AV, ends
    `follow_window_s` after it gives the AV back; braking again within the window goes on with the
    same episode. The AVs still watched are read each step (`watched`), their followers observed."""

    follow_window_s: float
    episodes: list[Episode] = field(default_factory=list)
    open_episodes: dict[str, Episode] = field(default_factory=dict)

    def start(self, av_id: str, time_s: float) -> None:
        """The controller took the AV (the first brake decision of an episode)."""
        if av_id in self.open_episodes:
            self.open_episodes[av_id].released_s = math.nan  # braking again within the window
            return
        episode = Episode(FollowerWatch(av_id, time_s))
        self.open_episodes[av_id] = episode
        self.episodes.append(episode)

    def release(self, av_id: str, time_s: float) -> None:
        """The AV was given back to its driver model."""
        episode = self.open_episodes.get(av_id)
        if episode is not None:
            episode.released_s = time_s

    def watched(self, time_s: float) -> list[str]:
        """The AVs whose follower is to be read this step (closing the episodes whose window is over)."""
        for av_id, episode in list(self.open_episodes.items()):
            if time_s > episode.released_s + self.follow_window_s:
                del self.open_episodes[av_id]
        return list(self.open_episodes)

    def observe(
        self, av_id: str, follower_id: str, gap_m: float, follower_speed_mps: float, av_speed_mps: float
    ) -> None:
        """One step of a watched AV's follower (bumper-to-bumper gap in m, speeds in m/s)."""
        self.open_episodes[av_id].watch.observe(follower_id, gap_m, follower_speed_mps, av_speed_mps)
