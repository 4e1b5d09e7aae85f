"""Additive noise δ(t) of eq. (8) / eq. (12), each with its known bound Δ = ‖δ‖∞ (Assumption 1).

Kinds (§4 and §5): none, constant c, a·cos t, bounded white noise a·n̄(t) (n̄ uniform in [−1, 1],
drawn independently per component and per step), and a·cos t + b·n̄(t) (§5 uses a = b = 1).
Random noise draws from a seeded ``numpy.random.Generator``: the same seed gives the same run.

The models read ``bound`` to apply the rule ζ = 5Δ.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

_BLOCK = 1024  # white-noise rows drawn at once (keeps the per-step cost at one copy)


class Noise:
    """Base class: δ(t) ∈ R^size, bounded by ``bound`` in the ∞-norm."""

    name = "noise"

    def __init__(self):
        self.size = 0
        self._buf = np.zeros(0)

    @property
    def bound(self) -> float:  # Δ
        raise NotImplementedError

    def reset(self, size: int, seed: int | None = 0) -> None:
        """Prepare for vectors of length ``size`` and (re)seed the generator."""
        self.size = int(size)
        self._buf = np.zeros(self.size)

    def sample(self, t: float, k: int) -> np.ndarray:
        """δ(t_k) as a vector of length ``size`` (a buffer owned by the noise: copy to keep)."""
        raise NotImplementedError

    def kernel_form(self) -> tuple[float, float, float] | None:
        """(c, a, b) such that δ_i(t) = c + a·cos t + b·n̄_i(t), or None if the noise is not of that form.

        A compiled step evaluates such a noise itself (``solvers.kernel``), with n̄ the rows of
        :attr:`block` handed out by :meth:`next_row`; the values equal those of :meth:`sample`.
        """
        return None

    @property
    def block(self) -> np.ndarray | None:
        """The (rows, size) block of uniform numbers n̄ ∈ [−1, 1] (None: the noise has no white part)."""
        return None

    def next_row(self) -> int:
        """Index into :attr:`block` of the next step's n̄ (advances the noise like :meth:`sample`)."""
        return 0

    def reserve(self, count: int) -> tuple[int, int]:
        """(row0, k): the rows of the next k ≤ count steps are row0 … row0 + k − 1 (here k = 1)."""
        return self.next_row(), 1

    def release(self, count: int) -> None:
        """Give back the last ``count`` reserved rows (here there is never one to give back)."""

    def describe(self) -> str:
        return self.name


class NoNoise(Noise):
    name = "none"

    @property
    def bound(self) -> float:
        return 0.0

    def sample(self, t, k):
        return self._buf

    def kernel_form(self):
        return 0.0, 0.0, 0.0


class ConstantNoise(Noise):
    name = "constant"

    def __init__(self, value: float = 0.5):
        super().__init__()
        self.value = float(value)

    @property
    def bound(self):
        return abs(self.value)

    def reset(self, size, seed=0):
        super().reset(size, seed)
        self._buf[:] = self.value

    def sample(self, t, k):
        return self._buf

    def kernel_form(self):
        return self.value, 0.0, 0.0

    def describe(self):
        return f"{self.value:g}"


# (the noise classes are alike by shape: one class per noise model of §4, each with the same interface)
class CosineNoise(Noise):
    """δ(t) = a·cos t in every component (§4 uses a = 0.2)."""

    name = "cos"

    def __init__(self, amplitude: float = 0.2):
        super().__init__()
        self.amplitude = float(amplitude)

    @property
    def bound(self):
        return abs(self.amplitude)

    def sample(self, t, k):
        self._buf[:] = self.amplitude * math.cos(t)
        return self._buf

    def kernel_form(self):
        return 0.0, self.amplitude, 0.0

    def describe(self):
        return f"{self.amplitude:g}·cos t"


class WhiteNoise(Noise):
    """δ(t) = a·n̄(t), n̄ uniform in [−1, 1] per component per step (§4 uses a = 0.5)."""

    name = "white"

    def __init__(self, amplitude: float = 0.5):
        super().__init__()
        self.amplitude = float(amplitude)
        self._rng = np.random.default_rng(0)
        self._block = np.zeros((0, 0))
        self._row = 0

    @property
    def bound(self):
        return abs(self.amplitude)

    def reset(self, size, seed=0):
        super().reset(size, seed)
        self._rng = np.random.default_rng(seed)
        if self._block.shape != (_BLOCK, self.size):  # allocated once, refilled in place
            self._block = np.empty((_BLOCK, self.size))
        self._row = _BLOCK

    @property
    def block(self):
        return self._block

    def next_row(self) -> int:
        if self._row >= _BLOCK:  # the same values as rng.uniform(-1, 1): −1 + 2·U[0, 1)
            self._rng.random(out=self._block)
            self._block *= 2.0
            self._block -= 1.0
            self._row = 0
        row = self._row
        self._row += 1
        return row

    def reserve(self, count: int) -> tuple[int, int]:
        """(row0, k): the next k ≤ count steps' n̄ are rows row0 … row0 + k − 1 of :attr:`block`.

        The same rows, in the same order, as k calls of :meth:`next_row` (k stops at the block's
        end); :meth:`release` gives back the ones a caller did not use.
        """
        row0 = self.next_row()
        k = min(int(count), _BLOCK - row0)
        self._row = row0 + k
        return row0, k

    def release(self, count: int) -> None:
        """Give back the last ``count`` rows of :meth:`reserve` (the next step gets them again)."""
        self._row -= int(count)

    def _next(self) -> np.ndarray:
        return self._block[self.next_row()]

    def sample(self, t, k):
        np.multiply(self._next(), self.amplitude, out=self._buf)
        return self._buf

    def kernel_form(self):
        return 0.0, 0.0, self.amplitude

    def describe(self):
        return f"{self.amplitude:g}·n̄(t)"


class CosinePlusWhite(WhiteNoise):
    """δ(t) = a·cos t + b·n̄(t) (§5 uses a = b = 1, so Δ = 2)."""

    name = "cos+white"

    def __init__(self, cos_amplitude: float = 1.0, white_amplitude: float = 1.0):
        super().__init__(white_amplitude)
        self.cos_amplitude = float(cos_amplitude)

    @property
    def bound(self):
        return abs(self.cos_amplitude) + abs(self.amplitude)

    def sample(self, t, k):
        np.multiply(self._next(), self.amplitude, out=self._buf)
        self._buf += self.cos_amplitude * math.cos(t)
        return self._buf

    def kernel_form(self):
        return 0.0, self.cos_amplitude, self.amplitude

    def describe(self):
        return f"{self.cos_amplitude:g}·cos t + {self.amplitude:g}·n̄(t)"


class FunctionNoise(Noise):
    """A user callable t ↦ float, added to every component. ``bound`` must be given or estimated."""

    name = "function"

    def __init__(self, fn: Callable[[float], float], bound: float):
        super().__init__()
        self.fn = fn
        self._bound = float(bound)

    @property
    def bound(self):
        return self._bound

    def sample(self, t, k):
        v = float(self.fn(t))
        if not math.isfinite(v):
            raise ValueError(f"noise callable returned a non-finite value {v} at t = {t}")
        self._buf[:] = v
        return self._buf


NOISE_KINDS = ("none", "constant", "cos", "white", "cos+white")


def make_noise(kind: str = "none", amplitude: float | None = None) -> Noise:
    """A noise by name (one of ``NOISE_KINDS``); ``amplitude`` scales it (None: the paper's)."""
    if kind == "none":
        return NoNoise()
    if kind == "constant":
        return ConstantNoise(0.5 if amplitude is None else amplitude)
    if kind == "cos":
        return CosineNoise(0.2 if amplitude is None else amplitude)
    if kind == "white":
        return WhiteNoise(0.5 if amplitude is None else amplitude)
    if kind == "cos+white":
        a = 1.0 if amplitude is None else amplitude
        return CosinePlusWhite(a, a)
    raise ValueError(f"unknown noise kind {kind!r}; valid kinds: {', '.join(NOISE_KINDS)}")


def as_noise(noise, times: np.ndarray | None = None) -> Noise:
    """Coerce ``noise`` (None, a Noise, a kind name, or a callable of t) into a Noise.

    For a callable, the bound Δ is max |δ(t_k)| over the run's time grid ``times``.
    """
    if noise is None:
        return NoNoise()
    if isinstance(noise, Noise):
        return noise
    if isinstance(noise, str):
        return make_noise(noise)
    if callable(noise):
        if times is None:
            raise ValueError("a callable noise needs the time grid to estimate its bound Δ")
        vals = np.array([float(noise(t)) for t in times])
        if not np.all(np.isfinite(vals)):
            raise ValueError("noise callable returned non-finite values")
        return FunctionNoise(noise, float(np.max(np.abs(vals))) if vals.size else 0.0)
    raise ValueError(
        f"noise must be None, a solvers.noise.Noise, one of {NOISE_KINDS}, or a callable of t; got {noise!r}"
    )
