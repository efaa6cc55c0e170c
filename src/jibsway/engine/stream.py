"""Runs that stream: the samples go to a *sink* a chunk at a time, so memory stays flat.

``simulate(system, options, sink=...)`` hands every finished chunk of samples to the sink
(:class:`Sink`: ``write(k0, block)`` and ``close()``) instead of keeping the trajectory;
the result then holds only the last sample (with the status, message and events).  Sinks
here: :class:`Collect` (keep every n-th sample in memory) and :class:`Tee` (several sinks);
:class:`jibsway.trajectory.TrajectoryWriter` writes a file and
:class:`jibsway.analysis.streaming.RunningMetrics` computes ``metrics.json``'s numbers.

How the kernel is fed
---------------------
:func:`jibsway.engine.rk4.run_rk4` addresses its output arrays by the absolute sample
index ``k`` (its time is ``k * dt``, and chunks must give the numbers of one long call).
:class:`Store` keeps only a window of rows ``lo .. hi`` of each array and gives the kernel
a view of that window *addressed by absolute sample*: an array of ``hi + 1`` rows whose
data pointer is moved back by ``lo`` rows, so that row ``k`` is the window's row
``k - lo``.  The kernel only touches rows ``k_begin - delay .. k_end`` of a chunk (the
sensor delay reads ``delay`` samples back), and :meth:`Store.window` keeps exactly those;
the rows before ``lo`` are never read or written.  These views never leave this module and
the engine's chunk loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple, Protocol

import numpy as np

STREAM_CHUNK = 10_000
"""Samples per chunk of a streamed run (about 4 MB of buffers for RASMC's 50 columns)."""


class Block(NamedTuple):
    """Consecutive complete samples of a run (rows of the result's arrays).

    The arrays are views of the engine's buffers, valid during the sink's ``write`` only:
    a sink that keeps rows copies them.
    """

    x: np.ndarray
    z: np.ndarray
    u: np.ndarray
    u_cmd: np.ndarray
    signals: np.ndarray
    p: np.ndarray = np.zeros((0, 0))
    """The plant's own states (rows, np); zero columns (or none given) for the rigid rope."""
    hoist: np.ndarray = np.zeros((0, 0))
    """With a hoist drive train, the hoist side's force on the rope (rows, 2)
    (:attr:`jibsway.engine.result.SimulationResult.hoist`); zero columns without one."""


class Sink(Protocol):
    """What a streamed run hands its samples to."""

    def write(self, k0: int, block: Block) -> None:
        """Samples ``k0 .. k0 + len(block.x) - 1`` (at ``t = k * dt``), in order, once each."""

    def close(self) -> None:
        """The run is over (the last block had its last sample)."""


class Tee:
    """Several sinks fed the same blocks, in order."""

    def __init__(self, *sinks: Sink) -> None:
        self.sinks = sinks

    def write(self, k0: int, block: Block) -> None:
        for s in self.sinks:
            s.write(k0, block)

    def close(self) -> None:
        for s in self.sinks:
            s.close()


class Collect:
    """Keep every ``stride``-th sample (``t = 0, stride dt, ...``) and the last one in memory.

    After the run, :attr:`k` holds the sample indices kept and :attr:`arrays` the rows
    (a :class:`Block` of whole arrays).  ``stride = 1`` keeps the whole trajectory.
    ``fields`` names the arrays of :class:`Block` kept; the others are kept zero columns
    wide.
    """

    def __init__(self, stride: int = 1, fields: Sequence[str] = Block._fields) -> None:
        self.stride = max(1, int(stride))
        self.fields = tuple(fields)
        self._parts: list[tuple[np.ndarray, Block]] = []
        self._last: tuple[np.ndarray, Block] | None = None
        self.k = np.zeros(0, dtype=np.int64)
        self.arrays: Block | None = None

    def write(self, k0: int, block: Block) -> None:
        m = block.x.shape[0]
        if m == 0:
            return
        first = (-k0) % self.stride
        ks = np.arange(k0 + first, k0 + m, self.stride)
        self._parts.append((ks, self._keep(block, slice(first, None, self.stride))))
        end = k0 + m - 1
        on_grid = end % self.stride == 0
        self._last = None if on_grid else (np.array([end]), self._keep(block, slice(m - 1, m)))

    def _keep(self, block: Block, rows: slice) -> Block:
        return Block(
            *(
                a[rows].copy() if name in self.fields else np.zeros((a[rows].shape[0], 0))
                for name, a in zip(Block._fields, block, strict=True)
            )
        )

    def close(self) -> None:
        parts = self._parts + ([self._last] if self._last is not None else [])
        self._parts, self._last = [], None
        if not parts:
            return
        self.k = np.concatenate([p[0] for p in parts])
        n = len(Block._fields)
        self.arrays = Block(*(np.concatenate([p[1][i] for p in parts]) for i in range(n)))


def thinning(dt: float, log_dt: float | None) -> int:
    """Samples per logged sample: ``log_dt / dt`` (1 without ``log_dt``)."""
    if log_dt is None:
        return 1
    return max(1, round(log_dt / dt))


def _addressed(buf: np.ndarray, lo: int) -> np.ndarray:
    """``buf`` seen as rows ``lo ..`` of an array addressed by absolute sample (see above)."""
    rows = lo + buf.shape[0]
    if buf.size == 0 or lo == 0:  # nothing to move: zero-width arrays are never touched
        return np.zeros((rows, *buf.shape[1:])) if buf.size == 0 else buf
    ptr = buf.__array_interface__["data"][0] - lo * buf.strides[0]
    if ptr <= 0:  # cannot happen with 64-bit heap addresses; refuse rather than wrap around
        raise MemoryError("a streamed run's buffer address would wrap around")
    holder = _Holder(buf, ptr, (rows, *buf.shape[1:]))
    return np.asarray(holder)


class _Holder:
    """Keeps the buffer alive behind an absolute-addressed view of it."""

    def __init__(self, buf: np.ndarray, ptr: int, shape: tuple[int, ...]) -> None:
        self.buf = buf
        self.__array_interface__ = {
            "version": 3,
            "shape": shape,
            "typestr": buf.dtype.str,
            "data": (ptr, False),
            "strides": None,
        }


class NoiseRows:
    """The sensor noise table of a run, made a window at a time.

    ``numpy.random.Generator.standard_normal`` gives the same numbers drawn in pieces as in
    one call, so these rows equal :meth:`jibsway.model.devices.Sensor.noise_table`'s.
    """

    def __init__(self, seed: int | None, std: Sequence[float]) -> None:
        self.rng = np.random.default_rng(seed)
        self.std = np.asarray(std, dtype=np.float64)
        self.made = 0  # rows drawn so far

    def draw(self, rows: int) -> np.ndarray:
        self.made += rows
        return self.rng.standard_normal((rows, 10)) * self.std


class Store:
    """The buffers of a streamed run: windows of rows for the kernel, chunks for the sink.

    Parameters
    ----------
    x0, z0
        The initial state and controller state (sample 0).
    n
        Number of steps (samples ``0 .. n``).
    nsig
        Controller signals per sample.
    p0
        The plant's own initial states (np; empty for the rigid rope).
    delay
        Sensor delay [samples]: the rows kept from one chunk to the next.
    noise
        The noise of a noisy sensor, or None.
    sink
        Where the finished samples go.
    chunk
        Steps per chunk (default :data:`STREAM_CHUNK`, read when the run starts).
    hoist
        Columns of the hoist side's force (:func:`jibsway.engine.contract.hoist_width`: 2
        with a hoist drive train, else 0).
    """

    def __init__(
        self,
        x0: np.ndarray,
        z0: np.ndarray,
        n: int,
        nsig: int,
        delay: int,
        noise: NoiseRows | None,
        sink: Sink,
        chunk: int | None = None,
        p0: np.ndarray | None = None,
        hoist: int = 0,
    ) -> None:
        self.n = n
        self.chunk = max(1, min(n, chunk or STREAM_CHUNK))
        self.delay = delay
        rows = delay + self.chunk + 1
        self.x = np.zeros((rows, 10))
        self.z = np.zeros((rows, z0.size))
        self.u = np.zeros((rows, 3))
        self.ucmd = np.zeros((rows, 3))
        self.sig = np.zeros((rows, nsig))
        p0 = np.zeros(0) if p0 is None else p0
        self.p = np.zeros((rows, p0.size))
        self.hoist = np.zeros((rows, hoist))
        self.x[0] = x0
        self.z[0] = z0
        self.p[0] = p0
        self.lo = 0  # the sample in row 0 of the buffers
        self.hi = 0  # the newest sample with a state in the buffers
        self.sink = sink
        self.handed = 0  # the next sample for the sink
        self._noise = noise
        self.noise_buf = np.zeros((self.chunk + 1, 10)) if noise is not None else np.zeros((1, 10))
        self.noise_lo = 0
        if noise is not None:
            self.noise_buf[:1] = noise.draw(1)
        self.noise_hi = 0  # the newest sample with noise in noise_buf

    def window(self, k_begin: int, k_end: int) -> tuple[np.ndarray, ...]:
        """Arrays for ``run_rk4(k_begin, k_end, ...)`` and ``log_final``, addressed by sample:
        ``out_x, out_z, out_u, out_ucmd, out_sig, out_p, out_hoist, noise``."""
        assert k_begin == self.hi and k_end - k_begin <= self.chunk
        lo = max(k_begin - self.delay, 0)
        if lo != self.lo:  # keep the rows the next chunk reads: the delay's history
            keep = slice(lo - self.lo, k_begin - self.lo + 1)
            for a in (self.x, self.z, self.p, self.hoist):  # hoist: the step into k_begin
                a[: keep.stop - keep.start] = a[keep]
            self.lo = lo
        assert k_end - self.lo < self.x.shape[0]
        self.hi = k_end
        noise = self.noise_buf
        if self._noise is not None:
            if k_begin != self.noise_lo:
                self.noise_buf[0] = self.noise_buf[k_begin - self.noise_lo]
                self.noise_lo = k_begin
            fresh = k_end - self.noise_hi
            if fresh > 0:
                at = self.noise_hi - self.noise_lo + 1
                self.noise_buf[at : at + fresh] = self._noise.draw(fresh)
                self.noise_hi = k_end
            noise = _addressed(self.noise_buf, self.noise_lo)
        return (
            _addressed(self.x, self.lo),
            _addressed(self.z, self.lo),
            _addressed(self.u, self.lo),
            _addressed(self.ucmd, self.lo),
            _addressed(self.sig, self.lo),
            _addressed(self.p, self.lo),
            _addressed(self.hoist, self.lo),
            noise,
        )

    def hand(self, k_stop: int) -> None:
        """Give the sink samples ``handed .. k_stop - 1`` (complete: state, inputs, signals)."""
        if k_stop <= self.handed:
            return
        rows = slice(self.handed - self.lo, k_stop - self.lo)
        self.sink.write(
            self.handed,
            Block(
                self.x[rows],
                self.z[rows],
                self.u[rows],
                self.ucmd[rows],
                self.sig[rows],
                self.p[rows],
                self.hoist[rows],
            ),
        )
        self.handed = k_stop

    def finish(self, last: int) -> tuple[np.ndarray, ...]:
        """Hand the samples up to ``last`` (the last valid one) and close the sink; return the
        last sample's rows ``out_x, out_z, out_u, out_ucmd, out_sig, out_p, out_hoist`` (one
        row each)."""
        self.hand(last + 1)
        self.sink.close()
        r = last - self.lo
        arrays = (self.x, self.z, self.u, self.ucmd, self.sig, self.p, self.hoist)
        return tuple(a[r : r + 1].copy() for a in arrays)


def rows_in_memory(samples: int, stride: int) -> int:
    """Rows :class:`Collect` keeps of a run of ``samples`` samples."""
    return math.ceil(samples / max(1, stride)) + 1
