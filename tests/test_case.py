"""Training cases: every derived quantity of METHOD.md sections 2-4 (the `landing hparams` values).

Expected values are the METHOD.md 3.3 table, recomputed by hand in the comments with the
formulas of 3.2: a = v^2 / r, theta_max = atan(3 a / 9.81), f_ag = 2 n_theta k_man omega / pi
(rounded to 2 decimals), t0 = sqrt(2 x_max / a), v_max = a t0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import landing
from landing.case import agent_frequency_hz, n_curriculum_steps, theta_max_rad

SIM08 = landing.get_case("simulation-rpm0.8")
SIM12 = landing.get_case("simulation-rpm1.2")
SIM16 = landing.get_case("simulation-rpm1.6")
HW = landing.get_case("hardware-rpm0.4")
ALL = (SIM08, SIM12, SIM16, HW)
IDS = [c.name for c in ALL]


# ------------------------------------------------------------------ simulation-rpm1.6 in full


def test_rpm16_kinematics_and_rates():
    h = SIM16.hparams()
    # omega = 1.6 / 2 = 0.8 rad/s; a = 1.6^2 / 2 = 1.28 m/s^2
    assert h["omega_mp_rad_s"] == pytest.approx(0.8)
    assert h["a_mp_max_m_s2"] == pytest.approx(1.28)
    # atan(3 * 1.28 / 9.81) = atan(0.391437) = 21.37723 deg; / 3 = 7.12574 deg
    assert h["theta_max_deg"] == pytest.approx(21.37723, abs=1e-5)
    assert h["delta_theta_deg"] == pytest.approx(7.12574, abs=1e-5)
    # 2 * 3 * 15 * 0.8 / pi = 72 / pi = 22.918 -> stored rounded: 22.92 Hz, dt = 0.043630 s
    assert h["f_ag_hz"] == 22.92
    assert h["agent_dt_s"] == pytest.approx(1 / 22.92, rel=1e-12)
    # t0 = sqrt(9 / 1.28) = 2.65165 s; v_max = 1.28 * 2.65165 = 3.39411 m/s
    assert h["t0_s"] == pytest.approx(2.65165, abs=1e-5)
    assert h["v_max_m_s"] == pytest.approx(3.39411, abs=1e-5)
    assert h["p_max_m"] == 4.5 and h["a_max_m_s2"] == pytest.approx(1.28)
    # ceil(0.5 ln(1 / 9) / ln 0.8 - 1) = ceil(4.923 - 1) = ceil(3.923) = 4 -> five steps
    assert h["n_cs"] == 4 and SIM16.n_steps == 5


def test_rpm16_reward_scale_and_q_scaling():
    # r_max,i = (|w_p| L + |w_v| + w_dur L) dt + |w_theta| L / n_theta = (94 L + 10) dt + 0.516667 L
    # L = 1:      104     * 0.0436300 + 0.516667 = 5.0542
    # L = 0.8:    85.2    * 0.0436300 + 0.413333 = 4.1306
    # L = 0.64:   70.16   * 0.0436300 + 0.330667 = 3.3917
    # L = 0.512:  58.128  * 0.0436300 + 0.264533 = 2.8007
    # L = 0.4096: 48.5024 * 0.0436300 + 0.211627 = 2.3278
    h = SIM16.hparams()
    assert np.round(h["r_max"], 3).tolist() == [5.054, 4.131, 3.392, 2.801, 2.328]
    # ratios r_max,i+1 / r_max,i (the repo's scale_modification_value list)
    assert np.round(h["q_scaling"], 4).tolist() == [0.8173, 0.8211, 0.8257, 0.8312]
    assert h["q_scaling"] == pytest.approx([0.817265, 0.821125, 0.825727, 0.831157], abs=1e-6)


def test_r_max_includes_the_negative_duration_term():
    # A6: r_max = r_p,max + r_v,max + r_theta,max + r_dur with r_dur = w_dur dt L < 0. Step 0:
    # (100 + 10 - 6) dt + 1.55 / 3 = 5.0542; without the duration term it would be 110 dt + 0.516667 = 5.3159.
    dt = 1 / 22.92
    assert SIM16.r_max[0] == pytest.approx(110 * dt + 1.55 / 3 - 6 * dt, rel=1e-12)
    assert SIM16.r_max[0] < 110 * dt + 1.55 / 3 - 0.1


def test_rpm16_limits_goals_and_metric_sizes():
    h = SIM16.hparams()
    # p_lim = 0.8^(2i), v_lim = 0.8^i, a_lim = 1
    assert h["p_lim"] == pytest.approx([1.0, 0.64, 0.4096, 0.262144, 0.16777216], rel=1e-12)
    assert h["v_lim"] == pytest.approx([1.0, 0.8, 0.64, 0.512, 0.4096], rel=1e-12)
    assert h["a_lim"] == [1.0] * 5
    # 4.5 m * p_lim = 4.5, 2.88, 1.843, 1.180, 0.755 m; 3.394 m/s * v_lim = 3.394, 2.715, 2.172, 1.738, 1.390
    assert np.round(h["p_lim_m"], 3).tolist() == [4.5, 2.88, 1.843, 1.180, 0.755]
    assert np.round(h["v_lim_m_s"], 3).tolist() == [3.394, 2.715, 2.172, 1.738, 1.390]
    # final-step goals: p 0.16777216 * 4.5 / 3 = 0.2517 m; v 0.4096 * 3.39411 / 3 = 0.4634 m/s;
    # a (1/3) 0.416 * 1.28 = 0.138667 * 1.28 = 0.1775 m/s^2
    assert h["p_goal_m"][-1] == pytest.approx(0.2517, abs=1e-4)
    assert h["v_goal_m_s"][-1] == pytest.approx(0.4634, abs=1e-4)
    assert h["a_goal_m_s2"][-1] == pytest.approx(0.1775, abs=1e-4)


def test_goals_of_earlier_steps_are_the_next_steps_limits():
    # A7: latest step beta = 1/3 (a: beta sigma_a = 0.138667); earlier steps: next step's p and v
    # limits, a: sigma_a = 0.416
    g = SIM16.goals(4)
    assert g["p"][:4] == pytest.approx(SIM16.p_lim[1:], rel=1e-12)
    assert g["v"][:4] == pytest.approx(SIM16.v_lim[1:], rel=1e-12)
    assert g["a"][:4] == pytest.approx([0.416] * 4)
    assert g["p"][4] == pytest.approx(0.16777216 / 3) and g["v"][4] == pytest.approx(0.4096 / 3)
    assert g["a"][4] == pytest.approx(0.416 / 3)
    # with step 1 latest, step 1 uses beta: 0.64 / 3 and 0.8 / 3
    g1 = SIM16.goals(1)
    assert g1["p"].tolist() == pytest.approx([0.64, 0.64 / 3])
    assert g1["v"].tolist() == pytest.approx([0.8, 0.8 / 3])


def test_hardware_final_goals():
    h = HW.hparams()
    # p 0.262144 * 1 / 3 = 0.0874 m; v 0.512 * 0.8 / 3 = 0.1365 m/s; a 0.138667 * 0.32 = 0.0444 m/s^2
    assert h["p_goal_m"][-1] == pytest.approx(0.0874, abs=1e-4)
    assert h["v_goal_m_s"][-1] == pytest.approx(0.1365, abs=1e-4)
    assert h["a_goal_m_s2"][-1] == pytest.approx(0.0444, abs=1e-4)
    # four steps: limits 1.0, 0.64, 0.4096, 0.262144 m (x_max = 1 m)
    assert h["p_lim_m"] == pytest.approx([1.0, 0.64, 0.4096, 0.262144])
    assert h["r_max"] == pytest.approx(SIM16.r_max[:4].tolist(), rel=1e-12)  # same f_ag, same weights


# ------------------------------------------------------------------ the four presets (METHOD.md 3.3)


@pytest.mark.parametrize(
    "case, f_ag, theta_deg, dtheta_deg, n_cs, t0, v_max",
    [
        # 36/pi = 11.459; atan(0.96/9.81); sqrt(9/0.32) = 5.30330; 0.32 * 5.30330
        (SIM08, 11.46, 5.58913, 1.86304, 4, 5.30330, 1.69706),
        # 54/pi = 17.189; atan(2.16/9.81); sqrt(9/0.72) = 3.53553; 0.72 * 3.53553
        (SIM12, 17.19, 12.41745, 4.13915, 4, 3.53553, 2.54558),
        (SIM16, 22.92, 21.37723, 7.12574, 4, 2.65165, 3.39411),
        # omega 0.4/0.5 = 0.8 -> 22.92; a = 0.16/0.5 = 0.32; sqrt(2/0.32) = 2.5; 0.32 * 2.5 = 0.8;
        # n_cs = ceil(0.5 ln(0.25) / ln 0.8 - 1) = ceil(2.106) = 3
        (HW, 22.92, 5.58913, 1.86304, 3, 2.5, 0.8),
    ],
    ids=IDS,
)
def test_preset_table(case, f_ag, theta_deg, dtheta_deg, n_cs, t0, v_max):
    h = case.hparams()
    assert h["f_ag_hz"] == f_ag
    assert h["theta_max_deg"] == pytest.approx(theta_deg, abs=1e-5)
    assert round(h["theta_max_deg"], 2) == round(theta_deg, 2)
    assert h["delta_theta_deg"] == pytest.approx(dtheta_deg, abs=1e-5)
    assert h["n_cs"] == n_cs and len(h["p_lim"]) == n_cs + 1 and len(h["r_max"]) == n_cs + 1
    assert h["t0_s"] == pytest.approx(t0, abs=1e-5)
    assert h["v_max_m_s"] == pytest.approx(v_max, abs=1e-5)


@pytest.mark.parametrize(
    "case, train_steps, threshold, eval_steps",
    [
        (SIM08, 229, 11, 263),  # int(11.46 * 20) = 229, int(11.46) = 11, int(11.46 * 23) = 263
        (SIM12, 343, 17, 395),  # int(343.8), int(17.19), int(395.37)
        (SIM16, 458, 22, 527),  # int(458.4), int(22.92), int(527.16)
        (HW, 458, 22, 527),
    ],
    ids=IDS,
)
def test_episode_lengths_and_success_threshold(case, train_steps, threshold, eval_steps):
    h = case.hparams()
    assert h["steps_per_train_episode"] == train_steps
    assert h["success_counter_threshold"] == threshold
    assert h["steps_per_eval_episode"] == eval_steps


@pytest.mark.parametrize(
    "case, r_max, ratios",
    [
        (SIM08, [9.592, 7.848, 6.453, 5.337, 4.444], [0.818195, 0.822238, 0.827046, 0.832701]),
        (SIM12, [6.567, 5.370, 4.412, 3.646, 3.033], [0.817718, 0.821667, 0.826370, 0.831911]),
        (HW, [5.054, 4.131, 3.392, 2.801], [0.817265, 0.821125, 0.825727]),
    ],
    ids=["simulation-rpm0.8", "simulation-rpm1.2", "hardware-rpm0.4"],
)
def test_reward_scale_of_the_other_cases(case, r_max, ratios):
    # RPM 0.8: dt = 1/11.46 = 0.087260: (94 + 10) * 0.087260 + 0.516667 = 9.5917
    assert np.round(case.r_max, 3).tolist() == r_max
    assert case.q_scaling == pytest.approx(ratios, abs=2e-6)  # METHOD: unrounded f_ag, 7th digit


def test_state_action_pairs_per_step():
    # 3 x 3 x 3 cells x 7 set-points x 3 actions = 567 (2835 over five steps)
    assert SIM16.hparams()["state_action_pairs_per_step"] == 567
    assert SIM16.pitch_grid_rad.shape == (7,)
    assert SIM16.pitch_grid_rad[[0, 3, 6]] == pytest.approx([-SIM16.theta_max_rad, 0.0, SIM16.theta_max_rad])


# ------------------------------------------------------------------ vectorised formulas


def test_theta_max_accepts_arrays():
    # a = 0.32, 0.72, 1.28 m/s^2 -> 5.58913, 12.41745, 21.37723 deg
    out = np.degrees(theta_max_rad(np.array([0.32, 0.72, 1.28])))
    assert out.shape == (3,)
    assert out == pytest.approx([5.58913, 12.41745, 21.37723], abs=1e-5)
    # k_a broadcasts too: k_a = 1 at a = 1.28 -> atan(0.130479) = 7.43390 deg
    out = np.degrees(theta_max_rad(1.28, np.array([1.0, 3.0])))
    assert out == pytest.approx([7.43390, 21.37723], abs=1e-5)


def test_agent_frequency_accepts_arrays_unrounded():
    # 6 * 15 * omega / pi: 36/pi, 54/pi, 72/pi
    out = agent_frequency_hz(np.array([0.4, 0.6, 0.8]))
    assert out.shape == (3,)
    assert out == pytest.approx([36 / math.pi, 54 / math.pi, 72 / math.pi], rel=1e-12)
    assert out == pytest.approx([11.4592, 17.1887, 22.9183], abs=1e-4)
    # n_theta broadcasts: n_theta = 1 at 0.8 rad/s -> 24/pi = 7.639
    assert agent_frequency_hz(0.8, np.array([1, 3])) == pytest.approx([24 / math.pi, 72 / math.pi])


def test_n_curriculum_steps_formula():
    assert n_curriculum_steps(1.0, 4.5, 0.8) == 4  # ceil(3.923)
    assert n_curriculum_steps(0.5, 1.0, 0.8) == 3  # ceil(2.106)
    # a 0.25 m platform in the 9 m zone: 0.5 ln(1/36) / ln 0.8 - 1 = 8.03 - 1 -> ceil(7.03) = 8
    assert n_curriculum_steps(0.25, 4.5, 0.8) == 8
    assert landing.TrainingCase(platform_size_m=0.25).n_steps == 9


def test_a_case_derives_everything_from_its_inputs():
    # a custom case at 1.0 m/s, r = 2 m: omega = 0.5, a = 0.5, theta_max = atan(1.5 / 9.81) = 8.6935 deg,
    # f_ag = 2 * 3 * 15 * 0.5 / pi = 45 / pi = 14.3239 -> 14.32 Hz
    c = SIM16.replace(name="custom", v_mp_m_s=1.0)
    assert c.a_mp_max_m_s2 == pytest.approx(0.5)
    assert math.degrees(c.theta_max_rad) == pytest.approx(8.69354, abs=1e-4)
    assert c.f_ag_hz == 14.32
    assert c.v_max_m_s == pytest.approx(0.5 * math.sqrt(9 / 0.5))


# ------------------------------------------------------------------ invalid cases


@pytest.mark.parametrize("sigma", [0.0, 1.0, 1.2, -0.5])
def test_sigma_outside_unit_interval_is_a_config_error(sigma):
    with pytest.raises(landing.ConfigError, match=r"\bsigma = "):
        landing.TrainingCase(sigma=sigma)


@pytest.mark.parametrize("n_theta", [0, -1])
def test_n_theta_below_one_is_a_config_error(n_theta):
    with pytest.raises(landing.ConfigError, match="n_theta"):
        landing.TrainingCase(n_theta=n_theta)


@pytest.mark.parametrize("size", [9.0, 12.0])
def test_platform_larger_than_fly_zone_is_a_config_error(size):
    with pytest.raises(landing.ConfigError, match="platform_size_m"):
        landing.TrainingCase(platform_size_m=size)


@pytest.mark.parametrize("key", ["x_max_m", "v_mp_m_s", "r_mp_m"])
def test_non_positive_geometry_is_a_config_error(key):
    with pytest.raises(landing.ConfigError, match=key):
        landing.TrainingCase(**{key: 0.0})


def test_unknown_case_lists_the_presets():
    with pytest.raises(landing.UnknownComponentError, match="simulation-rpm1.6"):
        landing.get_case("simulation-rpm2.0")
