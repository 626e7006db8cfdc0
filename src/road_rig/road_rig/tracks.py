"""Two road tracks on a periodic grid, and the four-post drive signals they give.

`RoadTracks` holds the left and right track heights on x = i dx, i = 0 ... N-1, periodic in
the road length, and interpolates them with periodic cubic splines (C2). Heights between grid
points are the spline's values and slopes its analytic derivative, so the post velocity
v dz/dx is the exact derivative of the post height that is published.

`FourPost` drives a truck at constant speed v over the tracks: the front axle is at
x_f = x_start + v t and the rear axle at x_f - L (L = wheelbase), so the rear posts see the
front tracks delayed by exactly L / v. Post order: fl, fr, rl, rr.
"""

import numpy as np


def envelope(z: np.ndarray, dx: float, length: float) -> np.ndarray:
    """Tyre enveloping: a centred moving average of `length` m (circular; 0 = none)."""
    width = int(round(length / dx))
    if width < 2:
        return z
    kernel = np.zeros_like(z)
    kernel[:width] = 1.0 / width
    kernel = np.roll(kernel, -(width // 2))
    return np.real(np.fft.ifft(np.fft.fft(z) * np.fft.fft(kernel)))


class RoadTracks:
    """Left and right track heights (m) on a periodic grid of spacing `dx` (m)."""

    def __init__(self, z_left: np.ndarray, z_right: np.ndarray, dx: float):
        if z_left.shape != z_right.shape or z_left.ndim != 1:
            raise ValueError("both tracks need the same 1-D shape")
        self.dx = float(dx)
        self.length = dx * z_left.size
        self.x = np.arange(z_left.size) * dx
        xs = np.append(self.x, self.length)
        from scipy.interpolate import CubicSpline  # here: only scenarios with tracks pay it

        self._splines = [
            CubicSpline(xs, np.append(z, z[0]), bc_type="periodic") for z in (z_left, z_right)
        ]
        self.z_left, self.z_right = z_left, z_right

    def height(self, x, side: int) -> np.ndarray:
        """Height (m) of track `side` (0 left, 1 right) at distance x (m), periodic."""
        return self._splines[side](np.mod(x, self.length))

    def slope(self, x, side: int) -> np.ndarray:
        """dz/dx of track `side` at distance x (m)."""
        return self._splines[side](np.mod(x, self.length), 1)


class FourPost:
    """The four post signals of a truck driving over `tracks` at `speed` m/s."""

    def __init__(self, tracks: RoadTracks, speed: float, wheelbase: float, x_start: float = 0.0):
        self.tracks, self.speed, self.wheelbase, self.x_start = tracks, speed, wheelbase, x_start

    def axle_positions(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Road distance (m) of the front and rear axle at times t (s)."""
        x_front = self.x_start + self.speed * np.asarray(t, dtype=float)
        return x_front, x_front - self.wheelbase

    def posts(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Heights (n, 4) m and velocities (n, 4) m/s, order fl, fr, rl, rr."""
        x_front, x_rear = self.axle_positions(t)
        xs = np.concatenate([x_front, x_rear])
        n = x_front.size
        z = np.empty((n, 4))
        zdot = np.empty((n, 4))
        for side in (0, 1):
            h = self.tracks.height(xs, side)
            s = self.tracks.slope(xs, side)
            z[:, side], z[:, 2 + side] = h[:n], h[n:]
            zdot[:, side], zdot[:, 2 + side] = self.speed * s[:n], self.speed * s[n:]
        return z, zdot
