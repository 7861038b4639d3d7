"""The sitting affordance model against hand-computed values (no simulation)."""

import math

import numpy as np
import pytest

from chair_imagination import affordance as aff
from chair_imagination.agent import C_KEY, link_reference_axes
from chair_imagination.settings import AffordanceSettings, DecisionSettings, Settings, SettingsError

S = AffordanceSettings()


def test_joint_score_zero_at_key():
    assert aff.joint_score(C_KEY, C_KEY, S.joint_weights, S.joint_threefold_lo, S.joint_threefold_hi) == 0.0


def test_joint_score_weights_and_threefold():
    q = C_KEY.copy()
    q[3] += 0.1            # chest_rotz: weight 1.0, inside ±π/6 -> 0.1
    q[13] += 0.5           # right hip_rotz: weight 0.8, inside [-π/4, π/3] -> 0.4
    q[14] += -0.6          # right knee: weight 0.5, below -π/6 -> tripled: 3*0.5*0.6 = 0.9
    q[6] += 1.0            # left shoulder: weight 0 -> nothing
    J = aff.joint_score(q, C_KEY, S.joint_weights, S.joint_threefold_lo, S.joint_threefold_hi)
    assert J == pytest.approx(0.1 + 0.4 + 0.9)


def test_joint_score_chest_locked_at_presit_value():
    # chest_rotz stays at C_pre's π/10 when motor-locked: |π/10 - π/6| = π/15 with weight 1.
    q = C_KEY.copy()
    q[3] = math.pi / 10
    J = aff.joint_score(q, C_KEY, S.joint_weights, S.joint_threefold_lo, S.joint_threefold_hi)
    assert J == pytest.approx(math.pi / 15)


def test_link_score():
    ref = link_reference_axes("reference")
    assert aff.link_score(ref, ref, S.link_weights, S.link_threefold) == pytest.approx(0.0)
    res = ref.copy()
    tilt = math.radians(30)  # pelvis tilted 30°: 1 - cos 30° = 0.1340, weight 1
    res[0] = [math.sin(tilt), 0.0, math.cos(tilt)]
    # right thigh vertical: 1 - 0 = 1 > 0.2929 -> weight 0.5 tripled
    res[2] = [1.0, 0.0, 0.0]
    L = aff.link_score(res, ref, S.link_weights, S.link_threefold)
    assert L == pytest.approx((1 - math.cos(tilt)) + 3 * 0.5 * 1.0)


def test_one_trials_link_score_is_the_batch_score_to_the_bit():
    # The sitting loop's tumble check uses the one-trial function; recorded verdicts used the
    # batch one.
    ref = link_reference_axes("key_configuration")
    axes = np.random.default_rng(5).normal(size=(2000, 4, 3))
    axes /= np.linalg.norm(axes, axis=2, keepdims=True)
    batch = aff.link_scores(axes, ref, S.link_weights, S.link_threefold)
    one = [aff.link_score(a, ref, S.link_weights, S.link_threefold) for a in axes]
    assert np.array_equal(np.array(one), batch)


def test_key_configuration_references_match_method_sheet():
    key = link_reference_axes("key_configuration")
    ref = link_reference_axes("reference")
    # In C_key the thighs point 15° below horizontal: score 1 - cos 15° = 0.034 vs the code's.
    assert 1 - key[2] @ ref[2] == pytest.approx(1 - math.cos(math.radians(15)), abs=1e-9)
    np.testing.assert_allclose(key[1], [-0.5, 0.0, math.sqrt(3) / 2], atol=1e-9)
    np.testing.assert_allclose(key[0], [0.0, 0.0, 1.0], atol=1e-9)


@pytest.mark.parametrize("counts, rule, ok", [
    ((0, 2, 2, 2, 0, 0), "paper", True),     # chest + both thighs, 6 points
    ((0, 0, 3, 3, 0, 0), "paper", False),    # no back contact
    ((1, 0, 1, 1, 0, 0), "paper", False),    # only 3 points
    ((0, 0, 3, 3, 0, 0), "reference", True),  # the code does not need the back
    ((0, 0, 1, 1, 2, 1), "reference", True),  # arms count in the total
    ((0, 0, 1, 1, 2, 1), "paper", False),
    ((5, 5, 0, 4, 0, 0), "paper", False),    # one thigh only
    # "back": an upper arm pushed forward (the last two counts) holds the back, and counts in P.
    ((0, 0, 2, 2, 1, 0, 1, 0), "back", True),
    ((0, 0, 2, 2, 1, 0, 1, 0), "paper", False),
    ((0, 0, 2, 2, 1, 1, 0, 0), "back", False),  # arms on armrests: pushed up, not forward
    ((0, 0, 2, 1, 1, 1, 1, 0), "back", False),  # 4 points
    ((0, 2, 2, 2, 0, 0), "back", True),          # six counts (records before the arm split) read as 0
    ((0, 0, 2, 2, 2, 0), "back", False),
])
def test_contacts(counts, rule, ok):
    assert aff.contacts_ok(counts, rule, 5) is ok


def test_back_touched():
    assert aff.back_touched((0, 0, 2, 2, 1, 0, 1, 0), "back")
    assert not aff.back_touched((0, 0, 2, 2, 1, 0, 1, 0), "paper")
    assert aff.back_touched((1, 0, 2, 2, 0, 0), "paper")
    assert not aff.back_touched((0, 0, 2, 2, 3, 3, 0, 0), "back")


def test_sitting_height():
    assert aff.sitting_height(0.40, 0.44) == pytest.approx(0.42)
    assert aff.sitting_height(float("nan"), 0.44) == pytest.approx(0.44)
    assert aff.sitting_height(float("nan"), float("nan")) == 0.0


def _trial(J, L, H, correct):
    return aff.TrialScore(J=J, L=L, H_m=H, contacts=(0, 3, 2, 2, 0, 0), correct=correct)


def test_pose_score_and_quality():
    trials = [_trial(0.5, 0.1, 0.45, True), _trial(1.0, 0.2, 0.41, True), _trial(3.0, 0.9, 0.2, False)]
    p = aff.pose_score(trials)
    assert p.N == 2 and p.n_trials == 3
    assert p.H_mean_correct_m == pytest.approx(0.43)
    assert p.H_mean_all_m == pytest.approx((0.45 + 0.41 + 0.2) / 3)
    assert p.J_mean == pytest.approx(0.75) and p.L_mean == pytest.approx(0.15)
    # paper: N H̄² / (J̄ L̄) = 2 * 0.43² / (0.75 * 0.15)
    assert aff.sitting_quality(p, "paper") == pytest.approx(2 * 0.43 ** 2 / (0.75 * 0.15))
    # reference: Σ 1/(J L) = 1/0.05 + 1/0.2
    assert aff.sitting_quality(p, "reference") == pytest.approx(20.0 + 5.0)
    assert aff.sitting_quality(None) == 0.0


def test_candidate_is_largest_N_times_H_and_ties_keep_first():
    a = aff.pose_score([_trial(1, 0.2, 0.4, True)] * 3 + [_trial(5, 1, 0.0, False)])  # N=3
    b = aff.pose_score([_trial(1, 0.2, 0.6, True)] * 2 + [_trial(5, 1, 0.0, False)] * 2)  # N=2
    none = aff.pose_score([_trial(5, 1, 0.3, False)])
    # correct-trial means: a 3*0.4 = 1.2, b 2*0.6 = 1.2 -> tie, keep the first
    assert aff.select_candidate([none, a, b], "correct_trials") == 1
    # all-trial means: a 3*(1.2/4) = 0.9, b 2*(1.2/4) = 0.6
    assert aff.select_candidate([none, a, b], "all_trials") == 1
    assert aff.select_candidate([none, b, a], "all_trials") == 2
    assert aff.select_candidate([none, None]) is None


def test_the_candidate_weighs_height_by_the_chosen_power():
    # An armchair on its back: 8 sittings at 0.35 m; upright: 5 at 0.52 m.
    on_back = aff.pose_score([_trial(1, 0.1, 0.35, True)] * 8)
    upright = aff.pose_score([_trial(1, 0.1, 0.52, True)] * 5)
    # N·H̄: 8*0.35 = 2.80 against 5*0.52 = 2.60; N·H̄²: 0.980 against 1.352
    assert aff.ranking_value(on_back, "correct_trials") == pytest.approx(2.80)
    assert aff.ranking_value(upright, "correct_trials", 2.0) == pytest.approx(1.352)
    assert aff.select_candidate([on_back, upright], "correct_trials") == 0
    assert aff.select_candidate([on_back, upright], "correct_trials", 2.0) == 1
    assert Settings().decision.candidate_height_power == 1.0
    assert Settings.preset("fast").decision.candidate_height_power == 2.0
    with pytest.raises(SettingsError):
        Settings().replace(decision={"candidate_height_power": 0.0})


@pytest.mark.parametrize("S, N, rule, chair", [
    (6.0, 1, "paper", True),     # S > S_thr and S > 0.1 N
    (4.0, 4, "paper", True),     # N >= N_thr and S > 0.4
    (4.0, 3, "paper", False),    # neither S > 5 nor N >= 4
    (0.3, 4, "paper", False),    # N >= 4 but S <= 0.1 N = 0.4
    (0.0, 0, "paper", False),
    (0.01, 1, "reference", True),
    (0.0, 0, "reference", False),
])
def test_decision(S, N, rule, chair):
    assert aff.decide(S, N, DecisionSettings(rule=rule)) is chair


def test_one_sitting_is_no_chair_on_quality_alone_with_min_N_for_S():
    # One near-perfect sitting: H 0.45 m, J 0.4, L 0.1 -> S = 0.45² / 0.04 = 5.06 > S_thr = 5.
    S = 0.45 ** 2 / (0.4 * 0.1)
    paper, two = DecisionSettings(), DecisionSettings(min_N_for_S=2)
    assert aff.decide(S, 1, paper) is True
    assert aff.decide(S, 1, two) is False
    assert aff.decide(S, 2, two) is True        # two such sittings: S alone still decides
    assert aff.decide(0.5, 4, two) is True      # N >= N_thr does not need S > S_thr
    assert aff.decide(4.9, 3, two) is False     # neither path
    assert Settings().decision.min_N_for_S == 1
    assert Settings.preset("fast").decision.min_N_for_S == 2
    assert Settings.preset("faithful").decision.min_N_for_S == 2
    with pytest.raises(SettingsError):
        DecisionSettings(min_N_for_S=0)
    # the threshold search decides with it too
    chair = aff.decide_all(np.array([S, S]), np.array([1, 2]), "paper", 5.0, 4, 0.1, 2)
    assert chair.tolist() == [False, True]
    assert "S > 5 with N ≥ 2" in " ".join(aff.explain(Settings.preset("fast").affordance, two))


def test_score_trial_correct_sitting():
    ref = link_reference_axes("key_configuration")
    q = C_KEY.copy()
    t = aff.score_trial(q, ref, (0, 2, 3, 3, 0, 0), (0.45, 0.46), S, C_KEY, ref)
    assert t.correct and t.J == 0 and t.L == pytest.approx(0) and t.H_m == pytest.approx(0.455)
    too_low = aff.score_trial(q, ref, (0, 2, 3, 3, 0, 0), (0.05, 0.05), S, C_KEY, ref)
    assert not too_low.correct


def test_back_rule_counts_arms_only_at_knee_height():
    """"back": an arm pushed forward stands in for the back on a seat 0.35-0.65 m high only; a
    head or chest contact counts at any height, as in the paper's rule."""
    a = AffordanceSettings()
    back = AffordanceSettings(contact_rule="back")
    arm = (0, 0, 2, 2, 1, 0, 1, 0)
    chest = (0, 1, 2, 2, 0, 0, 0, 0)
    H = np.array([0.30, 0.44, 0.64, 0.70, 1.2])
    n = len(H)
    J, L = np.full(n, 0.5), np.full(n, 0.1)
    assert aff.correct_sittings(J, L, H, [arm] * n, back).tolist() == [False, True, True, False, False]
    assert not aff.correct_sittings(J, L, H, [arm] * n, a).any()
    assert aff.correct_sittings(J, L, H, [chest] * n, back).all()
    assert aff.correct_sittings(J, L, H, [chest] * n, a).all()


def test_fast_counts_arms_from_a_low_sofas_seat():
    """``faithful`` and ``fast`` open the arms' window at 0.32 m (a low sofa's seat), not
    lower: a body on a low cart or platform (0.18-0.31 m) held at an arm from behind is not
    sitting on a chair."""
    from chair_imagination import Settings

    fast = Settings.preset("fast").affordance
    assert fast.arm_back_height_m == (0.32, 0.65) and Settings.preset("faithful").affordance == fast
    arm = (0, 0, 2, 2, 1, 0, 1, 0)
    H = np.array([0.31, 0.33, 0.34])
    ones = np.ones(len(H))
    assert aff.correct_sittings(0.5 * ones, 0.1 * ones, H, [arm] * len(H), fast).tolist() == [False, True, True]
    assert not aff.correct_sittings(0.5 * ones, 0.1 * ones, H, [arm] * len(H),
                                    AffordanceSettings(contact_rule="back")).any()


def test_a_high_seat_is_a_stool_for_one():
    """Above 0.70 m (the body's feet hang clear of the floor) ``faithful`` and ``fast`` take no
    seat wider than 0.65 m: a bar chair's seat, not a desk's or a counter's top.  At or below that
    height, or where the width is unknown (NaN), the width does not matter; the paper never
    checks it."""
    from chair_imagination import Settings

    fast = Settings.preset("fast").affordance
    assert (fast.high_seat_height_m, fast.max_high_seat_width_m) == (0.70, 0.65)
    assert Settings.preset("faithful").affordance == fast and Settings().affordance.max_high_seat_width_m == 0.0
    H = np.array([0.60, 0.70, 0.75, 0.75, 0.75, 0.75])
    width = np.array([1.20, 1.20, 0.40, 0.65, 0.66, np.nan])
    ones = np.ones(len(H))
    back = [(1, 1, 2, 2, 0, 0, 0, 0)] * len(H)
    ok = aff.correct_sittings(0.5 * ones, 0.1 * ones, H, back, fast, seat_width_m=width)
    assert ok.tolist() == [True, True, True, True, False, True]
    assert aff.correct_sittings(0.5 * ones, 0.1 * ones, H, back, AffordanceSettings(), seat_width_m=width).all()
    assert aff.correct_sittings(0.5 * ones, 0.1 * ones, H, back, fast).all()  # records without the width
    axes = link_reference_axes("key_configuration")
    one = dict(joint_positions=C_KEY, scored_axes=axes, contact_counts=back[0], thigh_z_m=(0.75, 0.75), s=fast,
               q_key=C_KEY, axes_ref=axes)
    assert aff.score_trial(**one, seat_width_m=0.45).correct and not aff.score_trial(**one, seat_width_m=1.2).correct
    assert "above 0.7 m the seat under the thighs is at most 65 cm wide" in aff.explain(fast, DecisionSettings())[0]
    with pytest.raises(ValueError, match="max_high_seat_width_m"):
        AffordanceSettings(max_high_seat_width_m=-0.1)
    with pytest.raises(ValueError, match="high_seat_height_m"):
        AffordanceSettings(high_seat_height_m=0.0)
