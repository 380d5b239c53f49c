"""The deck: a level horizontal motion plus heave, roll and pitch as sums of sines.

:class:`Deck` is what the factories return. Heave, roll and pitch are each a sum of sines
A sin(w t + p) per environment (arrays (N, 3, K): the degrees of freedom heave, roll, pitch
and K components, zero amplitudes pad), evaluated analytically with their derivatives. The
deck's attitude is R = Rz(bow) Ry(pitch) Rx(roll) (ZYX Euler angles of the deck frame: x
forward, y left, z up, in the world ENU frame), so its world angular velocity is
Rz(bow) (roll' cos(pitch), pitch', -roll' sin(pitch)).
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from landing import ConfigError, PlatformState
from landing.rotation import quat_from_euler

__all__ = ["Deck", "SineSet"]


class SineSet:
    """Per-environment sums of sines for heave (m), roll (rad) and pitch (rad).

    ``draw(mask, rng)`` (None: nothing random) redraws the masked environments' amplitudes,
    frequencies and phases at a reset; ``params`` are the config keys settable per
    environment, ``apply(mask, **values)`` recomputes the masked environments from them.
    """

    def __init__(self, n_envs: int, components: int, draw: Callable[[np.ndarray, np.random.Generator], None],
                 params: dict[str, float], apply: Callable[..., None],
                 check: Callable[[str, float, float], None]) -> None:
        self.amp = np.zeros((n_envs, 3, components))
        self.w = np.zeros((n_envs, 3, components))
        self.ph = np.zeros((n_envs, 3, components))
        self._draw, self._apply, self._check = draw, apply, check
        self.values = {k: np.full(n_envs, float(v)) for k, v in params.items()}
        self.base = np.zeros(n_envs)  # (N,) height of the platform origin, per environment
        self._coef: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._table: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def changed(self) -> None:
        """Forget the folded coefficients and the offsets' table (after amp, w or ph were written)."""
        self._coef = self._table = None

    def reset(self, mask: np.ndarray, rng: np.random.Generator) -> None:
        self._draw(mask, rng)
        self.changed()

    def set(self, mask: np.ndarray, **values: np.ndarray) -> None:
        for key, v in values.items():
            lo, hi = float(np.min(v)), float(np.max(v))
            self._check(key, lo, hi)
        for key, v in values.items():
            self.values[key][mask] = v
        self._apply(mask)
        self.changed()

    def check(self, key: str, low: float, high: float) -> None:
        self._check(key, low, high)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(value, rate, second derivative), each (..., N, 3) at times (..., N).

        A sin(w t + p) = sin(w t) A cos p + cos(w t) A sin p: one sine and cosine per frequency
        (the ship's three degrees of freedom share their frequencies), the phases folded into
        coefficients. Times that every environment shares relative to its first one (a chunk
        of physics steps, t0_n + o_k) go by sin(w (t0 + o)) = sin(w t0) cos(w o) + cos(w t0)
        sin(w o), with the table of w o kept while the frequencies and offsets stay.
        """
        n, dofs, _ = self.amp.shape
        if self._coef is None:
            self._coef = self._fold()
        w, on_sin, on_cos = self._coef
        lead = t.shape[:-1]
        tt = np.moveaxis(t.reshape(-1, n), 0, 1)  # (N, T)
        off = tt - tt[:, :1]
        if tt.shape[1] > 2 and np.all(np.abs(off - off[0]) <= 1e-12):
            cos_o, sin_o = self._offsets(off[0], w)  # (N, T, M)
            x0 = w * tt[:, :1]
            s0, c0 = np.sin(x0)[..., None], np.cos(x0)[..., None]
            out = cos_o @ (s0 * on_sin + c0 * on_cos) + sin_o @ (c0 * on_sin - s0 * on_cos)  # (N, T, 9)
        else:
            arg = tt[..., None] * w[:, None, :]
            out = np.sin(arg) @ on_sin + np.cos(arg) @ on_cos
        out = np.moveaxis(out, 0, 1).reshape(lead + (n, 3, dofs))
        return out[..., 0, :], out[..., 1, :], out[..., 2, :]

    def _offsets(self, o: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cached = self._table
        if cached is None or cached[0].shape != o.shape or np.abs(cached[0] - o).max() > 1e-12:
            arg = o[None, :, None] * w[:, None, :]
            cached = self._table = (o.copy(), np.cos(arg), np.sin(arg))
        return cached[1], cached[2]

    def _fold(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(w (N, M), coefficients of sin(w t) and of cos(w t) (N, M, 9): value, rate, second
        derivative of the 3 degrees of freedom)."""
        n, dofs, k = self.amp.shape
        if np.array_equal(self.w[:, 0], self.w[:, 1]) and np.array_equal(self.w[:, 0], self.w[:, 2]):
            w, amp, ph = self.w[:, 0], self.amp, self.ph  # (N, M), (N, 3, M)
        else:  # each degree of freedom its own frequencies: M = 3K, block-diagonal coefficients
            w = self.w.reshape(n, dofs * k)
            eye = np.eye(dofs)[None, :, :, None]
            amp = (eye * self.amp[:, None, :, :]).reshape(n, dofs, dofs * k)
            ph = np.broadcast_to(self.ph[:, None, :, :], (n, dofs, dofs, k)).reshape(n, dofs, dofs * k)
        p, q = amp * np.cos(ph), amp * np.sin(ph)
        wq = w[:, None]
        on_sin = np.concatenate([p, -q * wq, -p * wq * wq], 1).transpose(0, 2, 1).copy()
        on_cos = np.concatenate([q, p * wq, -q * wq * wq], 1).transpose(0, 2, 1).copy()
        return w.copy(), on_sin, on_cos


class Deck:
    """A :class:`landing.PlatformMotion` with attitude: horizontal motion + heave, roll, pitch.

    The platform origin is at (x, y) of the horizontal motion and at height
    :attr:`base_height_m` + heave; the deck rotates about it.
    """

    def __init__(self, horizontal: Any, sines: SineSet, bow_rad: float = 0.0) -> None:
        self.horizontal, self.sines = horizontal, sines
        self.bow_rad = float(bow_rad)
        sines.changed()  # the factory wrote its arrays
        self._cb, self._sb = np.cos(bow_rad), np.sin(bow_rad)
        self._own = tuple(sines.values)
        self._theirs = tuple(getattr(horizontal, "randomizable", ()))
        clash = sorted(set(self._own) & set(self._theirs))
        if clash:  # a key must name one parameter
            raise ConfigError(f"platform motion: the horizontal motion's key '{clash[0]}' clashes with the "
                              f"deck's; choose another horizontal motion")

    @property
    def base_height_m(self) -> np.ndarray:
        """(N,) the platform origin's mean height per environment (m)."""
        return self.sines.base.copy()

    @property
    def randomizable(self) -> tuple[str, ...]:
        """Config keys :meth:`set_params` accepts: the deck's, then the horizontal motion's."""
        return self._own + self._theirs

    def param(self, key: str) -> np.ndarray:
        if key in self._own:
            return self.sines.values[key].copy()
        return np.asarray(self.horizontal.param(key))

    def set_params(self, mask: np.ndarray, **values: np.ndarray) -> None:
        """Give the masked environments other config values from now on (deck or horizontal keys)."""
        mask = np.asarray(mask, dtype=bool)
        bad = sorted(set(values) - set(self.randomizable))
        if bad:
            raise ConfigError(f"platform motion: '{bad[0]}' cannot be set per environment "
                              f"(settable: {', '.join(self.randomizable) or 'none'})")
        own = {k: np.broadcast_to(np.asarray(v, dtype=float), (int(mask.sum()),)) if np.ndim(v) == 0 else
               np.asarray(v, dtype=float) for k, v in values.items() if k in self._own}
        theirs = {k: v for k, v in values.items() if k not in self._own}
        if own:
            self.sines.set(mask, **own)
        if theirs:
            self.horizontal.set_params(mask, **theirs)

    def check_param(self, key: str, low: float, high: float) -> None:
        """Raise a ConfigError if some value of ``key`` in [low, high] is out of the deck's limits."""
        if key in self._own:
            self.sines.check(key, low, high)
        elif hasattr(self.horizontal, "check_param"):
            self.horizontal.check_param(key, low, high)

    def reset(self, mask: np.ndarray, rng: np.random.Generator) -> None:
        """Redraw the masked environments: the horizontal motion's phase, then the deck's."""
        if hasattr(self.horizontal, "reset"):
            self.horizontal.reset(mask, rng)
        self.sines.reset(np.asarray(mask, dtype=bool), rng)

    def state(self, t_s: np.ndarray) -> PlatformState:
        t = np.asarray(t_s, dtype=float)
        t = np.broadcast_to(t, t.shape[:-1] + (self.sines.amp.shape[0],)) if t.ndim else np.full(
            self.sines.amp.shape[0], float(t))
        h = self.horizontal.state(t)
        x, xd, xdd = self.sines.evaluate(t)
        pos, vel, acc = (np.array(np.broadcast_to(a, t.shape + (3,)), dtype=float)
                         for a in (h.position_m, h.velocity_m_s, h.acceleration_m_s2))
        pos[..., 2] += self.sines.base + x[..., 0]
        vel[..., 2] += xd[..., 0]
        acc[..., 2] += xdd[..., 0]
        roll, pitch = x[..., 1], x[..., 2]
        droll, dpitch = xd[..., 1], xd[..., 2]
        quat = quat_from_euler(roll, pitch, np.full_like(roll, self.bow_rad))
        ox, oy, oz = droll * np.cos(pitch), dpitch, -droll * np.sin(pitch)
        omega = np.stack([self._cb * ox - self._sb * oy, self._sb * ox + self._cb * oy, oz], -1)
        return PlatformState(pos, vel, acc, quat, omega)
