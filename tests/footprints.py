"""An independent footprint-overlap check on a trajectories table (a plain module for the tests).

It uses none of the project's geometry: two rectangles (from the table's centre, heading, length and
width) overlap if a corner of one lies inside the other or two of their edges cross.
"""

from __future__ import annotations

import numpy as np
import pandas as pd


def _corners(
    x: np.ndarray, y: np.ndarray, heading_deg: np.ndarray, length: np.ndarray, width: np.ndarray
) -> np.ndarray:
    h = np.radians(heading_deg)
    ax, ay = np.sin(h), np.cos(h)
    points = [
        np.stack(
            [x + a * length / 2 * ax - b * width / 2 * ay, y + a * length / 2 * ay + b * width / 2 * ax],
            axis=-1,
        )
        for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))
    ]
    return np.stack(points, axis=1)  # (N, 4, 2)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _inside(point: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    sides = np.stack(
        [_cross(polygon[:, (k + 1) % 4] - polygon[:, k], point - polygon[:, k]) for k in range(4)], axis=1
    )
    return (sides >= 0).all(axis=1) | (sides <= 0).all(axis=1)


def _segments_cross(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    d1, d2 = _cross(p2 - p1, q1 - p1), _cross(p2 - p1, q2 - p1)
    d3, d4 = _cross(q2 - q1, p1 - q1), _cross(q2 - q1, p2 - q1)
    return (d1 * d2 <= 0) & (d3 * d4 <= 0)


def overlaps(trajectories: pd.DataFrame) -> pd.DataFrame:
    """Every (step, vehicle, person) whose footprints touch or overlap: columns t_s, vehicle_id,
    role, person_id, speed_mps (the vehicle's).
    """
    vehicles = trajectories[trajectories["kind"] == "vehicle"]
    persons = trajectories[trajectories["kind"] == "person"]
    pairs = persons.merge(vehicles, on="t_s", suffixes=("_p", "_v"))
    distance = np.hypot(pairs["x_m_p"] - pairs["x_m_v"], pairs["y_m_p"] - pairs["y_m_v"])
    reach = 0.5 * np.hypot(pairs["length_m_v"], pairs["width_m_v"]) + 0.5 * np.hypot(
        pairs["length_m_p"], pairs["width_m_p"]
    )
    pairs = pairs[distance <= reach + 1e-6].reset_index(drop=True)

    def corners(suffix: str) -> np.ndarray:
        return _corners(
            *(
                pairs[f"{c}_{suffix}"].to_numpy(dtype=float)
                for c in ("x_m", "y_m", "heading_deg", "length_m", "width_m")
            )
        )

    a, b = corners("v"), corners("p")
    hit = np.zeros(len(pairs), dtype=bool)
    for k in range(4):
        hit |= _inside(a[:, k], b) | _inside(b[:, k], a)
        for j in range(4):
            hit |= _segments_cross(a[:, k], a[:, (k + 1) % 4], b[:, j], b[:, (j + 1) % 4])
    found = pairs[hit]
    return pd.DataFrame(
        {
            "t_s": found["t_s"].to_numpy(),
            "vehicle_id": found["id_v"].astype(str).to_numpy(),
            "role": found["role_v"].astype(str).to_numpy(),
            "person_id": found["id_p"].astype(str).to_numpy(),
            "speed_mps": found["speed_mps_v"].to_numpy(),
        }
    )


def first_contacts(trajectories: pd.DataFrame) -> pd.DataFrame:
    """Each (vehicle, person) pair's first overlapping step."""
    found = overlaps(trajectories).sort_values(["t_s", "vehicle_id", "person_id"])
    return found.groupby(["vehicle_id", "person_id"], as_index=False).first()
