"""The sphere TTC as array code equals the scalar reference bit for bit (issue 27 part 4):
ttc.time_to_collision_many (the run's measures, the encounter replay) against ttc.time_to_collision
(the AV's decisions) on 20,000 random cases built to hit every branch of eqs. 11-15. (Deciding for
all AVs of a step with one array call was built and measured slower at the density bench's ~210
TTCs a step, docs/performance.md; the AVs decide one by one.)"""

from __future__ import annotations

import numpy as np
import pytest

from v2v_controller.ttc import NO_TTC_S, time_to_collision, time_to_collision_many

CASES = 20_000


def _cases(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Random pairs, a quarter each: on a collision course ahead (eq. 15), overlapping now (eq. 14),
    touching exactly (eq. 13: the pedestrian at R_r along x), anything (mostly eqs. 11-12), with
    some at no relative motion (a = 0) and some velocities on a coarse grid (exact ties)."""
    n = CASES
    kind = np.arange(n) % 4
    r_av = rng.uniform(0.5, 4.5, n)
    r_ped = rng.uniform(0.2, 2.0, n)
    r_r = r_av + r_ped
    x_av = rng.uniform(-500.0, 500.0, (n, 2))
    v_av = rng.normal(0.0, 12.0, (n, 2))
    v_ped = rng.normal(0.0, 1.5, (n, 2))
    offset = rng.uniform(-80.0, 80.0, (n, 2))
    ahead = kind == 0  # the pedestrian where the AV will be, within R_r of its path
    t = rng.uniform(0.1, 10.0, n)
    offset[ahead] = ((v_av - v_ped) * t[:, None])[ahead] + rng.uniform(-0.9, 0.9, (n, 2))[ahead] * r_r[
        ahead, None
    ]
    inside = kind == 1
    offset[inside] = rng.uniform(-0.7, 0.7, (n, 2))[inside] * r_r[inside, None]
    touching = kind == 2
    offset[touching] = np.column_stack([r_r, np.zeros(n)])[touching]
    still = rng.random(n) < 0.05
    v_ped[still] = v_av[still]
    grid = rng.random(n) < 0.1
    v_av[grid] = np.round(v_av[grid])
    v_ped[grid] = np.round(v_ped[grid])
    return x_av, v_av, x_av + offset, v_ped, r_av, r_ped


@pytest.mark.parametrize("overlap", ["tau_plus", "zero"])
def test_the_vectorised_sphere_ttc_equals_the_scalar_one_bit_for_bit(overlap: str) -> None:
    x_av, v_av, x_ped, v_ped, r_av, r_ped = _cases(np.random.default_rng(27))
    many = time_to_collision_many(x_av, v_av, x_ped, v_ped, r_av, r_ped, overlap)  # type: ignore[arg-type]
    one = np.array(
        [
            time_to_collision(x_av[i], v_av[i], x_ped[i], v_ped[i], r_av[i], r_ped[i], overlap)  # type: ignore[arg-type]
            for i in range(CASES)
        ]
    )
    assert np.array_equal(many.view(np.int64), one.view(np.int64))
    # Every branch was taken: no TTC, zero, and positive TTCs in numbers.
    assert (one == NO_TTC_S).sum() > 1000
    assert (one == 0.0).sum() > 500
    assert ((one > 0.0) & (one < NO_TTC_S)).sum() > 4000
