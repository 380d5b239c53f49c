"""Gymnasium environments on top of the simulated vehicle.

* ``landing/Basis1D-v0``: the paper's 1D basis training task. Discrete(3) actions (increase,
  decrease pitch, do nothing), observations the discretized state (c, p_d, v_d, a_d, i_theta),
  the paper's reward and termination (METHOD.md 4-5), curriculum step fixed by ``latest_step``.
* ``landing/Landing-v0``: the 2D landing task of the evaluation with continuous observations
  (relative position, velocity, filtered acceleration in the stability frame, relative yaw:
  10 floats, SI units; :func:`observation_scale` divides them into about [-1, 1]) and
  continuous attitude actions (roll, pitch in [-1, 1] x theta_max). ``reward="paper"`` (the
  default): +1 at a touchdown inside the platform, -1 when an episode terminates otherwise
  (touchdown outside, below h_min, out of the fly zone, diverged), else 0. ``reward="dense"``
  adds potential-based shaping (Ng et al. 1999, so the optimal policy is the same):
  ``Phi(s') - Phi(s)`` each step with ``Phi = -(|p_xy| / p_max + |v_xy| / v_max)`` (relative
  horizontal position and velocity). An episode is truncated after ``steps_per_eval_episode``
  agent steps (527 at 22.92 Hz: 23 s, the evaluation's) with reward 0: ``max_episode_steps`` in
  the spec, Gymnasium's TimeLimit semantics (truncated, not terminated; a learner bootstraps).
  ``gymnasium.make_vec("landing/Landing-v0", num_envs=N, vectorization_mode="vector_entry_point")``
  returns a natively batched vector env: all N vehicles advance in one simulator.

Both envs: at the end of an episode ``info["is_success"]`` (Landing: a touchdown inside the
platform; Basis1D: the basis task's success) and ``info["outcome"]`` (how it ended, and for a
touchdown the offset from the platform centre in m and the relative speed in m/s);
``reset(seed=s)`` gives the same episode whatever ran before (the observer's filter restarts as
a new one's); ``reset()`` after ``close()`` builds the simulator again; ``render_mode="rgb_array"``
draws the MuJoCo scene offscreen with a chase camera (``sim="mujoco"``; headless it needs an
OpenGL: ``MUJOCO_GL=egl``, which ``import landing`` sets when no display is present, from Debian's ``libegl1
libegl-mesa0 libgl1-mesa-dri``).

Gymnasium 1.x dropped entry-point plugin discovery, so the ids are registered when this
module is imported: ``import landing.gym_envs`` (or ``gymnasium.make("landing.learning.gym_envs:landing/Landing-v0")``).
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv

from ..case import DEFAULT_CASE, TrainingCase, get_case
from ..errors import ConfigError, MissingDependencyError
from ..registry import build_registry
from ..types import HUMMINGBIRD, PlatformGeometry, Setpoints
from ..vehicle.simulated import SimulatedVehicle, VehicleConfig
from .reward import End, Reward, basis_end, basis_success

__all__ = ["Basis1DEnv", "LandingEnv", "LandingVectorEnv", "register_envs", "observation_scale", "REWARDS",
           "ChaseRenderer"]

REWARDS = ("paper", "dense")
RENDER_SIZE = (360, 480)  # height, width in pixels


def observation_scale(case: Any) -> np.ndarray:
    """(10,) divisors that bring a Landing observation to about [-1, 1]: p_max, v_max, a_max, pi."""
    return np.array([case.p_max_m] * 3 + [case.v_max_m_s] * 3 + [case.a_max_m_s2] * 3 + [np.pi], dtype=np.float32)


def _check_reward(reward: str) -> str:
    if reward not in REWARDS:
        raise ConfigError(f"reward {reward!r} is not one of {', '.join(REWARDS)}")
    return reward


RENDER_MODES = ("human", "rgb_array")


def _check_render_mode(render_mode: str | None, sim: str) -> str | None:
    if render_mode not in (None, *RENDER_MODES):
        raise ConfigError(f"render_mode {render_mode!r} is not supported; use 'rgb_array', 'human' (or None)")
    if render_mode is not None and sim != "mujoco":
        raise ConfigError(f"render_mode {render_mode!r} draws the MuJoCo scene; use sim='mujoco' (got {sim!r})")
    return render_mode


class HumanWindow:
    """A pygame window showing RGB frames at ``fps`` (``render_mode="human"``; needs
    ``landing[render]``). Headless, pygame's dummy video driver (``SDL_VIDEODRIVER=dummy``) keeps
    the window in memory."""

    def __init__(self, fps: float) -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError:
            raise MissingDependencyError("render_mode 'human' shows a pygame window: pip install 'landing[render]' "
                                         "(or use render_mode='rgb_array')") from None
        self.pygame, self.fps = pygame, fps
        try:
            pygame.display.init()
        except pygame.error as exc:
            raise ConfigError(f"render_mode 'human' needs a display ({exc}); headless, use render_mode='rgb_array' "
                              f"or set SDL_VIDEODRIVER=dummy") from None
        self.screen: Any = None
        self.clock = pygame.time.Clock()

    def show(self, frame: np.ndarray) -> None:
        pg = self.pygame
        if not pg.display.get_init():  # another window of this process was closed (one display per process)
            pg.display.init()
        if pg.display.get_surface() is None or pg.display.get_surface().get_size() != (frame.shape[1], frame.shape[0]):
            pg.display.set_mode((frame.shape[1], frame.shape[0]))
            pg.display.set_caption("landing")
        self.screen = pg.display.get_surface()
        pg.surfarray.blit_array(self.screen, np.ascontiguousarray(frame.swapaxes(0, 1)))
        pg.event.pump()
        pg.display.flip()
        self.clock.tick(self.fps)

    def pixels(self) -> np.ndarray:
        """(H, W, 3) what the window shows now."""
        return self.pygame.surfarray.array3d(self.screen).swapaxes(0, 1)

    def close(self) -> None:
        self.pygame.display.quit()


class _Rendering:
    """``render()`` of the envs: ``"rgb_array"`` returns the chase camera's frame; ``"human"``
    draws it in a window at ``metadata["render_fps"]`` from ``reset()`` and ``step()``
    (Gymnasium's convention) and ``render()`` returns None."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 23}
    render_mode: str | None = None
    _renderer: ChaseRenderer | None = None
    window: HumanWindow | None = None

    def _simulator(self) -> Any:
        raise NotImplementedError

    def _frame(self) -> np.ndarray:
        if self._renderer is None:
            self._renderer = ChaseRenderer(self._simulator())
        return self._renderer.render()

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self._frame()
        self._show()
        return None

    def _show(self) -> None:
        if self.render_mode != "human":
            return
        if self.window is None:
            self.window = HumanWindow(self.metadata["render_fps"])
        self.window.show(self._frame())

    def _close_view(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self.window is not None:
            self.window.close()
            self.window = None


class ChaseRenderer:
    """Offscreen RGB frames of environment ``index`` of a MuJoCo simulator, from a camera that
    follows the vehicle (above it, looking at a point 40 % of the way to the platform, pulled
    back to keep both in view) with the model's headlight."""

    def __init__(self, simulator: Any, index: int = 0, size: tuple[int, int] = RENDER_SIZE,
                 distance_m: float = 6.0, elevation_deg: float = -30.0, azimuth_deg: float = 225.0) -> None:
        import mujoco

        if not hasattr(simulator, "mj_model"):
            raise ConfigError("rendering needs the MuJoCo simulator (sim='mujoco')")
        self.mujoco, self.sim, self.index = mujoco, simulator, index
        model = simulator.mj_model
        h, w = size
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, w)
        model.vis.global_.offheight = max(model.vis.global_.offheight, h)
        model.vis.headlight.ambient[:] = 0.45  # (visual settings only: the physics does not read them)
        model.vis.headlight.diffuse[:] = 0.7
        self.body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"vehicle{index}")
        self.platform_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"platform{index}")
        try:
            self.renderer = mujoco.Renderer(model, h, w)
        except Exception as exc:  # no OpenGL: one line naming the fix
            raise ConfigError(f"MuJoCo cannot render offscreen here ({exc}); headless, install Debian's "
                              f"libegl1 libegl-mesa0 libgl1-mesa-dri and set MUJOCO_GL=egl") from None
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.distance_m = distance_m
        self.camera.distance, self.camera.elevation, self.camera.azimuth = distance_m, elevation_deg, azimuth_deg

    def render(self) -> np.ndarray:
        mj, model = self.mujoco, self.sim.mj_model
        if not hasattr(self, "_data"):
            self._data = mj.MjData(model)
        # a copy of the positions: the simulator's own data is not touched (its trajectory
        # does not depend on whether anyone watches)
        self._data.qpos[:] = self.sim.mj_data.qpos
        mj.mj_kinematics(model, self._data)
        veh, plat = self._data.xpos[self.body], self._data.xpos[self.platform_body]
        # follows the vehicle, pulled back so that the platform stays in view
        self.camera.lookat[:] = 0.6 * veh + 0.4 * plat
        self.camera.distance = max(self.distance_m, 1.6 * float(np.linalg.norm(veh - plat)))
        self.renderer.update_scene(self._data, self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def _vehicle(n: int, case_name: str, sim: str, platform: str, seed: int, rate_hz: float | None = None,
             vconfig: VehicleConfig = VehicleConfig(), body: str | None = None) -> tuple[SimulatedVehicle, Any]:
    """``platform``: a motion, ``MOTION:KEY=VALUE[:...]`` or a case scenario; ``body``: a vehicle preset."""
    from ..scenarios import motion_config, resolve_scenario

    reg = build_registry()
    case = get_case(case_name)
    vehicle = HUMMINGBIRD if body is None else reg.build("vehicle", body, None)
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)
    simulator = reg.build("simulator", sim, n_envs=n, vehicle=vehicle, platform=geometry,
                          timestep_s=vconfig.timestep_s, gravity_m_s2=vconfig.gravity_m_s2, seed=seed)
    scen = resolve_scenario(reg, case, platform)
    motion = reg.build("platform_motion", scen.motion,
                       motion_config(reg, scen.motion, scen.motion_config, f"platform '{platform}'"), n_envs=n, case=case)
    veh = SimulatedVehicle(simulator, motion, vehicle=vehicle, platform=geometry,
                           agent_rate_hz=rate_hz or case.f_ag_hz, config=vconfig, seed=seed)
    return veh, reg


class Basis1DEnv(_Rendering, gym.Env):
    """The 1D basis task of one curriculum step (N = 1), with the paper's reward."""

    def __init__(self, case: str = "simulation-rpm1.6", sim: str = "mujoco", platform: str = "rpm",
                 latest_step: int | None = None, seed: int = 0, body: str | None = None,
                 render_mode: str | None = None) -> None:
        self.case = get_case(case)
        self._args = (case, sim, platform, seed, body)
        self.render_mode = _check_render_mode(render_mode, sim)
        self.veh, reg = _vehicle(1, case, sim, platform, seed, body=body)
        self.disc = reg.build("discretizer", "curriculum", case=self.case)
        self.latest = self.case.n_cs if latest_step is None else int(latest_step)
        self.action_space = spaces.Discrete(3)
        self.observation_space = spaces.MultiDiscrete(np.array(self.disc.state_shape))
        self.reward_fn = Reward(self.case, 1)
        self._idx = np.array([self.case.n_theta])
        self._state = np.zeros((1, 5), dtype=np.int64)
        self._counter = np.zeros(1, dtype=np.int64)
        self._n = np.zeros(1, dtype=np.int64)

    def _observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        c, obs = self.case, self.veh.observation
        p = np.clip(obs.position_m[:, 0] / c.p_max_m, -1, 1)
        v = np.clip(obs.velocity_m_s[:, 0] / c.v_max_m_s, -1, 1)
        a = np.clip(obs.acceleration_m_s2[:, 0] / c.a_max_m_s2, -1, 1)
        return self.disc.discretize(p, v, a, self._idx, self.latest), p, v, a

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if self.veh is None:  # closed: a new simulator
            case, sim, platform, s0, body = self._args
            self.veh, _ = _vehicle(1, case, sim, platform, s0, body=body)
        if seed is not None:
            self.veh.reseed(seed)
            self.veh.observer.restart(np.ones(1, bool))
        c = self.case
        x0 = float(np.clip(self.np_random.normal(0, c.init_sigma_m), -c.x_max_m, c.x_max_m)) if self.latest == 0 \
            else float(self.np_random.uniform(-c.x_max_m, c.x_max_m))
        self.veh.reset(np.ones(1, bool), np.array([[x0, 0.0, c.z_init_train_m]]), 0.0, Setpoints.hold(1, c.v_z_ref_m_s))
        self._idx[:] = c.n_theta
        for _ in range(self.veh.settle_intervals):
            self.veh.advance()
        self.veh.begin_episode(np.ones(1, bool))
        self._state, p, v, _ = self._observe()
        self.reward_fn.start(np.ones(1, bool), p, v, np.zeros(1), self._state[:, 0])
        self._counter[:] = 0
        self._n[:] = 0
        self._show()
        return self._state[0].copy(), {}

    def _simulator(self) -> Any:
        return self.veh.sim

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        c = self.case
        delta = {0: 1, 1: -1, 2: 0}[int(action)]
        self._idx = np.clip(self._idx + delta, 0, 2 * c.n_theta)
        sp = Setpoints.hold(1, c.v_z_ref_m_s)
        sp.pitch_rad[:] = c.pitch_grid_rad[self._idx]
        self.veh.advance(sp)
        new, p, v, _ = self._observe()
        self._n += 1
        self._counter = np.where(new[:, 0] == self._state[:, 0], self._counter + 1, 0)
        success = basis_success(c, self._counter, new, self.latest)
        td = self.veh.touchdown
        end = basis_end(c, self._n, self.veh.vehicle_state().position_m, success,
                        td.happened | td.engine_contact, self.veh.diverged, self.veh.floor_drop_m())
        r = self.reward_fn(p, v, sp.pitch_rad / c.theta_max_rad, self._state[:, 0], new[:, 0], end, np.ones(1, bool))
        self._state = new
        code = End(int(end[0]))
        info: dict[str, Any] = {"end": code.name.lower()}
        if code is not End.NONE:
            info["is_success"] = code is End.SUCCESS
            info["outcome"] = {"end": code.name.lower(), "steps": int(self._n[0]),
                               "position_m": self.veh.vehicle_state().position_m[0].tolist()}
        self._show()
        return new[0].copy(), float(r[0]), code not in (End.NONE, End.TIMEOUT), code is End.TIMEOUT, info

    def close(self) -> None:
        self._close_view()
        if self.veh is not None:
            self.veh.sim.close()
            self.veh = None  # type: ignore[assignment]


class _Landing2D:
    """N batched 2D landing episodes (no autoreset); shared by the single and vector envs.

    ``vehicle``: a :class:`SimulatedVehicle` of n environments built by the caller (a run's
    config: :mod:`landing.runs` builds it), else one of ``case``/``sim``/``platform``/``body``."""

    def __init__(self, n: int, case: str, sim: str, platform: str, seed: int, body: str | None = None,
                 reward: str = "paper", vehicle: SimulatedVehicle | None = None) -> None:
        self.case = case if isinstance(case, TrainingCase) else get_case(case)
        self.n = n
        self.reward = _check_reward(reward)
        self._args = (case, sim, platform, seed, body)
        self._given = vehicle is not None
        self.veh = vehicle if vehicle is not None else _vehicle(n, case, sim, platform, seed, body=body)[0]
        self.rng = np.random.default_rng(seed)
        self.steps = np.zeros(n, dtype=np.int64)
        self.max_steps = self.case.steps_per_eval_episode
        self._phi = np.zeros(n)

    def reopen(self) -> None:
        """After :meth:`close`: a new simulator of the same arguments."""
        if self.veh is None:
            if self._given:
                raise ConfigError("this env's simulator was built by its caller and is closed; build a new env")
            case, sim, platform, seed, body = self._args
            self.veh = _vehicle(self.n, case, sim, platform, seed, body=body)[0]

    def close(self) -> None:
        if self.veh is not None:
            self.veh.sim.close()
            self.veh = None  # type: ignore[assignment]

    def reseed(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.veh.reseed(seed)
        self.veh.observer.restart(np.ones(self.n, bool))

    def obs(self) -> np.ndarray:
        o = self.veh.observation
        return np.concatenate([o.position_m, o.velocity_m_s, o.acceleration_m_s2, o.yaw_rad[:, None]],
                              axis=1).astype(np.float32)

    def potential(self) -> np.ndarray:
        o, c = self.veh.observation, self.case
        return -(np.linalg.norm(o.position_m[:, :2], axis=1) / c.p_max_m
                 + np.linalg.norm(o.velocity_m_s[:, :2], axis=1) / c.v_max_m_s)

    def reset(self, mask: np.ndarray) -> None:
        c, m = self.case, int(mask.sum())
        pos = np.zeros((self.n, 3))
        pos[mask, 0] = self.rng.uniform(-c.x_max_m, c.x_max_m, m)
        pos[mask, 1] = self.rng.uniform(-c.x_max_m, c.x_max_m, m)
        pos[:, 2] = c.z_init_eval_m
        self.veh.reset(mask, pos, 0.0, Setpoints.hold(self.n, c.v_z_ref_m_s, c.eval_yaw_rel_rad))
        self.veh.observe_now(mask)
        self.veh.begin_episode(mask)
        self.steps[mask] = 0
        self._phi[mask] = self.potential()[mask]

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """obs, reward, terminated, truncated, and the episode-end figures (arrays of n;
        meaningful where terminated | truncated)."""
        c = self.case
        a = np.clip(np.asarray(action, dtype=float).reshape(self.n, 2), -1, 1) * c.theta_max_rad
        sp = Setpoints(a[:, 0], a[:, 1], np.full(self.n, c.v_z_ref_m_s), np.full(self.n, c.eval_yaw_rel_rad))
        self.veh.advance(sp)
        self.steps += 1
        pos = self.veh.vehicle_state().position_m
        td = self.veh.touchdown
        offset = td.offset_xy_m()
        inside = (np.abs(offset) <= c.platform_size_m / 2).all(1)
        drop = self.veh.floor_drop_m()
        low, out = pos[:, 2] < c.h_min_eval_m - (0.0 if drop is None else drop), (np.abs(pos[:, :2]) >= c.x_max_m).any(1)
        diverged = np.asarray(self.veh.diverged, dtype=bool)
        terminated = td.happened | diverged | low | out
        truncated = ~terminated & (self.steps >= self.max_steps)
        success = td.happened & inside
        reward = np.where(success, 1.0, np.where(terminated, -1.0, 0.0))
        if self.reward == "dense":
            phi = self.potential()
            reward = reward + np.where(terminated | truncated, 0.0, phi - self._phi)
            self._phi = phi
        end = np.where(diverged, "diverged", np.where(
            td.happened, np.where(inside, "touchdown", "touchdown_outside"),
            np.where(low, "min_altitude", np.where(out, "fly_zone", np.where(truncated, "timeout", "")))))
        ends = {"is_success": success, "end": end, "steps": self.steps.copy(),
                "touchdown_offset_m": np.where(td.happened, np.linalg.norm(offset, axis=1), np.nan),
                "touchdown_rel_speed_m_s": np.where(td.happened, np.linalg.norm(td.relative_velocity_m_s, axis=1),
                                                    np.nan)}
        return self.obs(), reward, terminated, truncated, ends


def _outcome(ends: dict[str, Any], i: int) -> dict[str, Any]:
    return {"end": str(ends["end"][i]), "steps": int(ends["steps"][i]),
            "touchdown_offset_m": float(ends["touchdown_offset_m"][i]),
            "touchdown_rel_speed_m_s": float(ends["touchdown_rel_speed_m_s"][i])}


def _box() -> tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-np.inf, np.inf, (10,), np.float32)
    act = spaces.Box(-1.0, 1.0, (2,), np.float32)
    return obs, act


class LandingEnv(_Rendering, gym.Env):
    """The 2D landing task, one environment (see the module docstring)."""

    def __init__(self, case: str = "simulation-rpm1.6", sim: str = "mujoco", platform: str = "rpm", seed: int = 0,
                 body: str | None = None, reward: str = "paper", render_mode: str | None = None):
        self.render_mode = _check_render_mode(render_mode, sim)
        self.core = _Landing2D(1, case, sim, platform, seed, body, reward)
        self.observation_space, self.action_space = _box()

    def _simulator(self) -> Any:
        return self.core.veh.sim

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.core.reopen()
        if seed is not None:
            self.core.reseed(seed)
        self.core.reset(np.ones(1, bool))
        self._show()
        return self.core.obs()[0], {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, r, term, trunc, ends = self.core.step(np.asarray(action)[None])
        info: dict[str, Any] = {}
        if term[0] or trunc[0]:
            info = {"is_success": bool(ends["is_success"][0]), "outcome": _outcome(ends, 0)}
        self._show()
        return obs[0], float(r[0]), bool(term[0]), bool(trunc[0]), info

    def close(self) -> None:
        self._close_view()
        self.core.close()


class LandingVectorEnv(VectorEnv):
    """N 2D landing environments in one simulator batch, with next-step autoreset.

    At an episode end, ``info`` holds ``is_success``, ``end`` (str), ``steps``,
    ``touchdown_offset_m`` and ``touchdown_rel_speed_m_s`` as (N,) arrays with Gymnasium's
    ``_name`` masks (True where an episode ended this step)."""

    def __init__(self, num_envs: int = 1, case: str = "simulation-rpm1.6", sim: str = "mujoco", platform: str = "rpm",
                 seed: int = 0, body: str | None = None, reward: str = "paper",
                 vehicle: SimulatedVehicle | None = None, **_: Any) -> None:
        self.num_envs = num_envs
        self.core = _Landing2D(num_envs, case, sim, platform, seed, body, reward, vehicle)
        self.single_observation_space, self.single_action_space = _box()
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self.metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}
        self._needs_reset = np.zeros(num_envs, dtype=bool)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        self.core.reopen()
        if seed is not None:
            self.core.reseed(seed)
        self.core.reset(np.ones(self.num_envs, bool))
        self._needs_reset[:] = False
        return self.core.obs(), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        if self._needs_reset.any():
            self.core.reset(self._needs_reset)
        obs, r, term, trunc, ends = self.core.step(actions)
        r = np.where(self._needs_reset, 0.0, r)
        term = term & ~self._needs_reset
        trunc = trunc & ~self._needs_reset
        self._needs_reset = term | trunc
        info: dict[str, Any] = {}
        if self._needs_reset.any():
            for k, v in ends.items():
                info[k], info["_" + k] = v, self._needs_reset.copy()
        return obs, r, term, trunc, info

    def close_extras(self, **kwargs: Any) -> None:
        self.core.close()


def register_envs() -> None:
    """Register ``landing/Basis1D-v0`` and ``landing/Landing-v0`` with Gymnasium (idempotent)."""
    if "landing/Landing-v0" in gym.registry:
        return
    case = get_case(DEFAULT_CASE)
    # the envs end their own episodes at these counts too (Basis1D: the paper's timeout; Landing:
    # truncated, the evaluation's 23 s), so a case with other limits keeps its own
    gym.register("landing/Basis1D-v0", entry_point="landing.learning.gym_envs:Basis1DEnv",
                 max_episode_steps=case.steps_per_train_episode)
    gym.register("landing/Landing-v0", entry_point="landing.learning.gym_envs:LandingEnv",
                 vector_entry_point="landing.learning.gym_envs:LandingVectorEnv",
                 max_episode_steps=case.steps_per_eval_episode)


register_envs()
