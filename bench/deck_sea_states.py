"""The ship deck per WMO sea state (docs/DECKS.md): the table's H_s and T_0, the default vessel's
3-sigma heave and tilt (the bounds the limits use), the origin height that keeps the deck above
the ground and the start height the fly zone then needs, plus the sampled deck's 4 std(heave)
and peak tilt over 1 h (8 trials), and the hard tilt bound of those trials (hypot of the sums
of their roll and pitch amplitudes: no time exceeds it). Deterministic (seeded); analytic, no
simulator.

    python bench/deck_sea_states.py [--heading 150] [--speed 5] [--aft 0]
"""
import argparse
import math

import numpy as np

import landing
from landing.plugins.motion_deck import START_CLEARANCE_M, ShipConfig, ship_bounds
from landing.plugins.motion_deck._waves import SEA_STATES
from landing.registry import build_registry

ap = argparse.ArgumentParser()
ap.add_argument("--heading", type=float, default=150.0)
ap.add_argument("--speed", type=float, default=5.0)
ap.add_argument("--aft", type=float, default=0.0, help="deck_aft_m: the deck's distance aft of the centre")
args = ap.parse_args()
reg = build_registry()
tall = landing.get_case("simulation-rpm1.6").replace(z_init_eval_m=100.0, z_init_train_m=100.0)
print(f"wave_heading_deg {args.heading:g}, forward_speed_m_s {args.speed:g}, deck_aft_m {args.aft:g}, "
      f"default hull (30 x 7 x 1.8 m, T_roll 5 s, zeta 0.1)")
print("| sea state | H_s (m) | T_0 (s) | 3-sigma heave (m) | 3-sigma tilt (deg) | origin height (m) | "
      "start height needed (m) | sampled 4 std heave (m) | sampled peak tilt (deg) | "
      "hard tilt bound, max of 8 trials (deg) | trials drawn again for the tilt |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
for state in sorted(SEA_STATES):
    try:
        cfg = ShipConfig(sea_state=state, wave_heading_deg=args.heading, forward_speed_m_s=args.speed,
                         deck_aft_m=args.aft)
    except landing.ConfigError as exc:
        (_, _, hs), (_, _, t0) = SEA_STATES[state]
        print(f"| {state} | {hs} | {t0} | refused: {exc} |")
        continue
    hs, t0 = cfg.wave(state)
    heave, tilt = ship_bounds(cfg, hs, t0, args.speed, math.radians(args.heading))
    m = reg.build("platform_motion", "ship", cfg, n_envs=8, case=tall)
    m.reset(np.ones(8, bool), np.random.default_rng(0))
    t = np.arange(0.0, 3600.0, 0.1)[:, None] * np.ones(8)
    s = m.state(t)
    z = s.position_m[..., 2] - m.base_height_m
    q = s.quaternion_wxyz
    peak = float(np.degrees(np.arccos(np.clip(1 - 2 * (q[..., 1] ** 2 + q[..., 2] ** 2), -1, 1))).max())
    base = float(m.base_height_m[0])
    amp = m.sines.amp  # the sum of a trial's amplitudes bounds its angles at every time
    hard = float(np.degrees(np.hypot(amp[:, 1].sum(-1), amp[:, 2].sum(-1))).max())
    top = landing.PlatformGeometry().top_height_m
    size = landing.get_case("simulation-rpm1.6").platform_size_m
    reach = size / math.sqrt(2) * math.sin(math.radians(tilt))
    need = base + heave + top + reach + START_CLEARANCE_M
    print(f"| {state} | {hs:g} | {t0:g} | {heave:.2f} | {tilt:.1f} | {base:.2f} | {need:.2f} | "
          f"{4 * z.std(0).mean():.2f} | {peak:.1f} | {hard:.1f} | {m.draw_counts['redrawn']} of "
          f"{m.draw_counts['draws']} |")
