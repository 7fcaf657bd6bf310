"""pinv-vs's scale-free switch (issue 17 item 5): the rule against an independent implementation, its invariance
to units, and the runs it makes on paper-3r and on real arms.

The reference is the constraint of eq. (5) solved in numpy: scipy's null-space basis of J, H_bm's rows
normalised, numpy's SVD truncated at the cutoff; where every direction is kept on a square J_vs it must be the
paper's term J_vs^-1 [0; y] (eqs. 7 and 16), an identity.
"""

import numpy as np
import pytest
from conftest import ROOT, blocks, random_states
from scipy.linalg import null_space

import flexbase
from flexbase.controllers.base import VS_CUTOFF
from flexbase.controllers.nullspace import coupled_directions
from flexbase.results.io import end_warnings

EXAMPLES = ROOT / "examples"


def _reference(J, H_bm, y, cutoff):
    U = null_space(J)
    d = np.linalg.norm(H_bm, axis=1)
    W, s, Vt = np.linalg.svd((H_bm / d[:, None]) @ U, full_matrices=False)
    keep = s >= cutoff
    return U @ Vt[keep].T @ np.diag(1.0 / s[keep]) @ W[:, keep].T @ (y / d), int(keep.sum())


@pytest.mark.parametrize("name", ["paper-fast", "xarm7-mount-line"])
def test_the_map_is_the_truncated_normalised_solution_and_the_papers_term_where_all_are_kept(name):
    robot = flexbase.load_scenario(name).robot
    rng = np.random.default_rng(3)
    seen = set()
    for x in random_states(robot, 8, seed=4):
        J, H_bm, _, _, _ = blocks(robot, x)
        y = rng.normal(0.0, 1.0, robot.k)
        for cutoff in (1e-9, 0.05, 0.3):
            S, kept = coupled_directions(J, H_bm, cutoff)
            ref, ref_kept = _reference(J, H_bm, y, cutoff)
            assert kept == ref_kept
            seen.add(kept)
            np.testing.assert_allclose(S @ y, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max(initial=1.0))
            np.testing.assert_allclose(J @ (S @ y), 0.0, atol=1e-9 * np.abs(S @ y).max(initial=1.0))
            if kept == robot.k:  # every direction met: H_bm ddq_n = y, the paper's J_vs^-1 [0; y]
                paper = np.linalg.solve(np.vstack([J, H_bm]), np.concatenate([np.zeros(robot.m), y]))
                np.testing.assert_allclose(S @ y, paper, rtol=1e-7, atol=1e-9 * np.abs(paper).max())
    assert len(seen) > 1  # the cutoffs drop directions in some states and keep them in others


def test_the_rule_is_scale_free():
    """Another unit for one base direction (its row of H_bm and its demanded force scaled alike) and a heavier
    arm (H_bm and G_b scaled alike) change neither which directions are met nor the joint acceleration."""
    robot = flexbase.load_scenario("xarm7-mount-line").robot
    rng = np.random.default_rng(8)
    for x in random_states(robot, 5, seed=9):
        J, H_bm, _, _, _ = blocks(robot, x)
        y = rng.normal(0.0, 1.0, robot.k)
        S, kept = coupled_directions(J, H_bm, VS_CUTOFF)
        scale = np.diag([1e3, 1.0, 1e-2, 7.0])  # mm for the first axis, ...
        S2, kept2 = coupled_directions(J, scale @ H_bm, VS_CUTOFF)
        S3, kept3 = coupled_directions(J, 40.0 * H_bm, VS_CUTOFF)
        assert kept == kept2 == kept3
        np.testing.assert_allclose(S2 @ (scale @ y), S @ y, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(S3 @ (40.0 * y), S @ y, rtol=1e-8, atol=1e-12)


@pytest.fixture(scope="module")
def paper_slow_runs():
    base = flexbase.load_scenario("paper-slow")
    return (flexbase.simulate(base), flexbase.simulate(base.replace(b_b_threshold=None)))


def test_on_paper_3r_the_default_switches_around_the_papers_crossing_only(paper_slow_runs):
    """paper-slow with the default rule instead of the paper's threshold: the same crossing of the algorithmic
    singularity, vibration suppression off only about it (and once more at rest, where the arm's drift brings det
    J_vs near zero again), the peak within 5 % and the tip on the path."""
    paper, scale_free = (r.summary() for r in paper_slow_runs)
    assert paper["completed"] and scale_free["completed"]
    end = paper["path_end_time_s"]
    (crossing,) = [c for c in scale_free["singularity_crossings_s"] if c <= end]
    assert abs(crossing - paper["singularity_crossings_s"][0]) < 0.01
    first = scale_free["vs_off_intervals_s"][0]
    assert first[0] < crossing < first[1] and first[1] - first[0] < 0.5
    assert all(start > end for start, _ in scale_free["vs_off_intervals_s"][1:])
    assert scale_free["peak_base_vibration_m"] == pytest.approx(paper["peak_base_vibration_m"], rel=0.05)
    assert scale_free["max_tip_error_m"] < 1e-5


@pytest.mark.parametrize("name", ["panda-mount-line", "xarm7-mount-line", str(EXAMPLES / "ur5-mount-line.toml"),
                                  str(EXAMPLES / "kinova-mount-line.toml")])
def test_on_real_arms_vibration_suppression_switches_on_and_lowers_the_peak(name):
    """With the paper's rule the term never switches on (xArm) or diverges (Panda); with the default it is on in
    the mount directions the self-motion can move, and the peak vibration is below pinv's."""
    base = flexbase.load_scenario(name).replace(controller="pinv-vs")
    run = flexbase.simulate(base)
    pinv = flexbase.simulate(base.replace(controller="pinv")).summary()
    s = run.summary()
    assert s["completed"], s["message"]
    assert np.mean(run.vs_active) > 0.9
    assert 0 < np.mean(run.b_b * run.det_jvs) < 1  # some directions met, not all: the weakest is dropped
    assert s["peak_base_vibration_m"] < pinv["peak_base_vibration_m"]
    assert s["max_tip_error_m"] < 1e-4


def test_a_run_whose_suppression_never_switched_on_says_so():
    """xarm7-mount-line by the paper's absolute threshold (its |det J_vs| ~ 1e-9: |b_b| >> 1e6 throughout)."""
    scenario = flexbase.load_scenario("xarm7-mount-line").replace(controller="pinv-vs", b_b_threshold=1e6)
    run = flexbase.simulate(scenario)
    assert not run.vs_active.any()
    warnings = end_warnings(scenario, run, run.summary())
    assert any("never switched on" in w for w in warnings), warnings
