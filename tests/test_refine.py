"""The fitted error model of the optimizing pass, the burst test of the controls and
where an oscillating plan's steps are halved (docs/accuracy.md, "Fitted rates",
"Bursts" and "Oscillating plans")."""

from __future__ import annotations

import numpy as np

from ffplanner.analysis.accuracy import BURST_LIMIT, oscillations
from ffplanner.analysis.refine import (
    ORDER,
    OSCILLATION_GLOBAL,
    OSCILLATION_MARGIN,
    fitted_rates,
    oscillating_intervals,
    oscillation_nodes,
    oscillation_reach,
    predicted_error,
    refined_grid,
)


def _sizes(t: np.ndarray, density, order) -> np.ndarray:
    """Contribution sizes of intervals whose error density scales like h^order(t)."""
    tm = 0.5 * (t[1:] + t[:-1])
    h = np.diff(t)
    # per unit time, times the step: as (N-1, one target, one output) contributions
    return (density(tm) * h ** order(tm) * h)[:, None, None]


def test_fitted_rates_recover_the_observed_order():
    """Contributions of order 2 on [0, 1) and of order 6 on [1, 2]: the fitted rates
    recover both from two levels, the second with every step halved."""
    order = lambda tm: np.where(tm < 1.0, 2.0, 6.0)  # noqa: E731
    dens = lambda tm: 1.0 + 0.5 * np.sin(3 * tm)  # noqa: E731
    tc = np.linspace(0.0, 2.0, 201)
    tf = np.linspace(0.0, 2.0, 401)
    p = fitted_rates(tc, _sizes(tc, dens, order), tf, _sizes(tf, dens, order), [slice(0, 1)])
    tm = 0.5 * (tf[1:] + tf[:-1])
    inner = (tm > 0.1) & (tm < 0.9)
    far = (tm > 1.1) & (tm < 1.9)
    assert np.allclose(p[inner], 2.0, atol=0.05), p[inner]
    assert np.allclose(p[far], 6.0, atol=0.05), p[far]
    # the same grid twice: nothing observed, the assumed order
    same = fitted_rates(tf, _sizes(tf, dens, order), tf, _sizes(tf, dens, order), [slice(0, 1)])
    assert np.all(same == ORDER)


def test_a_growing_step_costs_the_observed_rate():
    """Where the observed rate is high, the optimizing pass keeps the steps fine: the
    prediction of doubling a step there is 2^p, not 4, and the grid it picks is finer
    there than the one of the assumed order."""
    t = np.linspace(0.0, 2.0, 401)
    contrib = np.full((400, 1, 1), 1e-7)
    rates = np.where(0.5 * (t[1:] + t[:-1]) < 1.0, ORDER, 8.0)
    m = np.full(400, 0.5)
    assumed = predicted_error(contrib, [slice(0, 1)], m)
    fitted = predicted_error(contrib, [slice(0, 1)], m, rates)
    assert np.isclose(assumed, 400 * 1e-7 * 4) and np.isclose(fitted, 200 * 1e-7 * (4 + 256))
    coarse = refined_grid(t, contrib, [slice(0, 1)], 1e-4, coarsen=0.25)
    graded = refined_grid(t, contrib, [slice(0, 1)], 1e-4, coarsen=0.25, rates=rates)
    h = np.diff(graded)
    assert len(graded) > len(coarse)
    right = h[graded[1:] > 1.2]
    left = h[graded[1:] < 0.8]
    assert right.max() < 0.75 * left.min(), (right.max(), left.min())
    # refinement (m >= 1) keeps the assumed order whatever the rates
    assert predicted_error(contrib, [slice(0, 1)], np.full(400, 2.0), rates) == predicted_error(
        contrib, [slice(0, 1)], np.full(400, 2.0)
    )


def test_a_burst_oscillates_and_the_start_mode_does_not():
    """A zig-zag on a few nodes mid-horizon, 20 times the control's size, oscillates
    although its 95th-percentile zig-zag is small; a zig-zag at the first nodes (the
    start mode) and a start transient of an idle control do not."""
    t = np.linspace(0.0, 2.0, 401)
    smooth = np.sin(np.pi * t)
    zig = np.where(np.arange(401) % 2, 1.0, -1.0)
    burst = smooth + 20.0 * zig * np.exp(-(((t - 0.8) / 0.01) ** 2))
    start = smooth + 20.0 * zig * (np.arange(401) < 12)
    idle = 1e-6 * smooth + 0.02 * zig * (np.arange(401) < 8)
    u = np.stack([burst, start, 50.0 * smooth + idle * 0, idle], axis=1)
    ratios, osc = oscillations(t, u, ["burst", "start", "big", "idle"], 0.15)
    assert ratios["burst"] < 0.15  # the 95th percentile does not see it
    assert [o.actuator for o in osc] == ["burst"]
    assert osc[0].burst > BURST_LIMIT and abs(osc[0].t - 0.8) < 0.02
    assert "burst" in osc[0].describe(0.15)


def test_a_start_zigzag_is_marked_where_it_is_and_a_long_one_whole():
    """A zig-zag on the first 8 of 120 nodes (a start transient) marks those intervals
    and as many again after them, nothing else; the same zig-zag over a third of the
    horizon marks every interval (for :func:`oscillation_reach` to place), as does a call
    that names no control."""
    t = np.linspace(0.0, 1.6, 120)
    smooth = np.sin(np.pi * t / 1.6)
    zig = np.where(np.arange(120) % 2, 1.0, -1.0)
    start = smooth + 0.5 * zig * (np.arange(120) < 8)
    long = smooth + 0.5 * zig * (np.arange(120) < 40)
    u = np.stack([start, long], axis=1)
    local = oscillating_intervals(t, oscillation_nodes(t, u, [0], 0.15))
    assert local.shape == (119,)
    last = 8  # the last node whose neighbours still zig-zag, and the span's length after it
    assert local[:last].all() and local[: 2 * last].all() and not local[2 * last + 2 :].any()
    assert local.mean() <= OSCILLATION_GLOBAL
    assert oscillating_intervals(t, oscillation_nodes(t, u, [1], 0.15)).all()
    assert oscillating_intervals(t, oscillation_nodes(t, u, [], 0.15)).all()


def test_a_long_zigzag_is_halved_up_to_the_end_of_the_motion():
    """A zig-zag on nodes 20 … 60 of 120 (over a quarter of the horizon) marks every
    interval for :func:`oscillating_intervals`; its reach is every interval up to the end
    of the motion (t = 1.2 s), before the zig-zag and past its end too, and leaves the
    post-actuation after it alone. A zig-zag that outlasts the motion is marked to a
    margin after its end; naming no control marks everything."""
    t = np.linspace(0.0, 1.6, 120)
    k = np.arange(120)
    zig = np.where(k % 2, 1.0, -1.0)
    u = (np.sin(np.pi * t / 1.6) + 0.5 * zig * ((k >= 20) & (k <= 60)))[:, None]
    nodes = oscillation_nodes(t, u, [0], 0.15)
    assert oscillating_intervals(t, nodes).all()
    mid = 0.5 * (t[1:] + t[:-1])
    reach = oscillation_reach(t, nodes, motion_end=1.2)
    assert np.array_equal(reach, mid <= 1.2)
    late = oscillation_reach(t, nodes, motion_end=0.3)
    last = 61  # the last node whose neighbours still zig-zag is 60 or 61
    assert late[: last + OSCILLATION_MARGIN].all() and not late[last + OSCILLATION_MARGIN + 2 :].any()
    assert oscillation_reach(t, oscillation_nodes(t, u, [], 0.15), motion_end=1.2).all()
