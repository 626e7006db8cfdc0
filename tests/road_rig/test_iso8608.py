"""ISO 8608 road synthesis: spectrum, r.m.s., left/right coherence, rear delay, determinism."""

import numpy as np
import pytest
from scipy import integrate, signal

from road_rig import coherence, iso8608
from road_rig.scenarios import build

SEEDS = range(16)
OCTAVES = [(0.02 * 2**k, min(0.04 * 2**k, 2.0)) for k in range(7)]  # 0.02 ... 2 cycles/m


def test_class_table_matches_iso_8608():
    """Gd(n0) and the r.m.s. of the 0.011-2.83 cycles/m band as tabulated for ISO 8608."""
    table = {"A": (16, 3.8), "B": (64, 7.6), "C": (256, 15.2), "D": (1024, 30.5),
             "E": (4096, 60.9), "F": (16384, 122), "G": (65536, 244), "H": (262144, 487)}
    for cls, (gd0, rms_mm) in table.items():
        assert iso8608.CLASSES[cls] == pytest.approx(gd0 * 1e-6)
        assert iso8608.rms_band(gd0 * 1e-6, 0.011, 2.83) * 1e3 == pytest.approx(rms_mm, rel=0.01)
        lo, hi = iso8608.class_limits(cls)
        assert np.sqrt(lo * hi) == pytest.approx(gd0 * 1e-6)


def _band_power(n, p, lo, hi, gd0):
    """Estimated and expected power of the Welch bins with centres in [lo, hi): each bin
    stands for [n - dn/2, n + dn/2], so the expected value integrates Gd over that span."""
    sel = (n >= lo) & (n < hi)
    dn = n[1] - n[0]
    span = (n[sel][0] - dn / 2, n[sel][-1] + dn / 2)
    expected, _ = integrate.quad(lambda x: iso8608.gd(x, gd0), *span)
    return np.sum(p[sel]) * dn, expected


def _road_psd(name, seeds, **opts):
    """Welch PSD of the left and right tracks as the posts see them (n in cycles/m)."""
    spectra = []
    for seed in seeds:
        sc = build(name, seed=seed, **opts)
        length = sc.options["road_length"]
        dt = 0.0025
        t = np.arange(0.0, length / sc.speed, dt)
        z, _ = sc.posts(t)
        f, p = signal.welch(z[:, :2].T, fs=1.0 / dt, nperseg=int(500.0 / sc.speed / dt))
        spectra.append(p * sc.speed)  # G_d(n) = v G_t(f), n = f / v
    return f / sc.speed, np.mean(spectra, axis=0), sc


@pytest.mark.parametrize("name, seeds", [("iso_C", SEEDS), ("less", range(16, 32))])
def test_psd_within_15_percent_in_every_octave_band(name, seeds):
    n, p, sc = _road_psd(name, seeds)
    gd0 = sc.gd0                     # the class's level, or less's calibrated one
    for lo, hi in OCTAVES:
        for track in (0, 1):
            got, expected = _band_power(n, p[track], lo, hi, gd0)
            assert got == pytest.approx(expected, rel=0.15), (lo, hi, track)


def test_rms_elevation_matches_the_band_value():
    """Mean square over seeds (the synthesis the scenarios use) against the analytic band."""
    gd0 = iso8608.CLASSES["B"]
    for n_min, seeds in ((0.011, 60), (0.05, 20)):
        rng = np.random.default_rng(0)
        var = [np.var(iso8608.synthesize_tracks(gd0, 1000.0, 0.02, rng, n_min=n_min)[0])
               for _ in range(seeds)]
        assert np.sqrt(np.mean(var)) == pytest.approx(iso8608.rms_band(gd0, n_min, 2.83),
                                                      rel=0.05)
    z = build("iso_B", seed=0).tracks.z_left  # one 1000 m realisation: same order
    assert np.std(z) == pytest.approx(iso8608.rms_band(gd0, 0.011, 2.83), rel=0.35)


def test_isotropic_coherency_equals_the_2d_isotropic_integral():
    """rho(n) = G_LR / Gd of a 2-D spectrum ~ |kappa|^-3, integrated numerically."""
    width = 1.84
    for n in (0.01, 0.03, 0.1, 0.3):
        def s2(m, n=n):
            return (n**2 + m**2) ** -1.5
        auto = 2 * integrate.quad(s2, 0, np.inf)[0]
        cross = 2 * integrate.quad(s2, 0, np.inf, weight="cos", wvar=2 * np.pi * width)[0]
        assert coherence.isotropic(np.array([n]), width)[0] == pytest.approx(cross / auto,
                                                                            rel=1e-4)


def test_left_right_coherence_follows_the_isotropic_model():
    sxx = syy = sxy = 0
    for seed in SEEDS:
        tr = build("iso_C", seed=seed).tracks
        fs = 1.0 / tr.dx
        n, pxx = signal.welch(tr.z_left, fs=fs, nperseg=int(200 / tr.dx))
        _, pyy = signal.welch(tr.z_right, fs=fs, nperseg=int(200 / tr.dx))
        _, pxy = signal.csd(tr.z_left, tr.z_right, fs=fs, nperseg=int(200 / tr.dx))
        sxx, syy, sxy = sxx + pxx, syy + pyy, sxy + pxy
    gamma2 = np.abs(sxy) ** 2 / (sxx * syy)
    width = build("iso_C").options["track_width"]
    for n0 in (0.02, 0.05, 0.1, 0.2, 0.5, 1.0):
        k = np.argmin(np.abs(n - n0))
        assert gamma2[k] == pytest.approx(coherence.isotropic(n[k : k + 1], width)[0] ** 2,
                                          abs=0.08), n0
    # the cross-spectrum is real (isotropy): its phase stays near 0 where coherence is high
    sel = (n > 0.015) & (n < 0.1)
    assert np.all(np.abs(np.angle(sxy[sel])) < 0.3)


def test_coherence_models_independent_and_identical():
    same = build("iso_C", seed=3, coherence="identical").tracks
    assert np.array_equal(same.z_left, same.z_right)
    ind = build("iso_C", seed=3, coherence="independent").tracks
    assert abs(np.corrcoef(ind.z_left, ind.z_right)[0, 1]) < 0.3


def test_rear_posts_see_the_front_tracks_delayed_by_wheelbase_over_speed():
    for speed in (19.44, 7.0):
        sc = build("less", seed=4, speed=speed)
        t = np.linspace(1.0, 19.0, 2001)
        tau = sc.options["wheelbase"] / speed
        z, zd = sc.posts(t)
        z0, zd0 = sc.posts(t - tau)
        np.testing.assert_allclose(z[:, 2:], z0[:, :2], rtol=0, atol=1e-12)
        np.testing.assert_allclose(zd[:, 2:], zd0[:, :2], rtol=0, atol=1e-10)


def test_velocity_is_the_derivative_of_the_height():
    sc = build("badly", seed=2)
    t = np.arange(0.0, 5.0, 1e-4)
    z, zd = sc.posts(t)
    integral = integrate.cumulative_trapezoid(zd, t, axis=0, initial=0.0)
    np.testing.assert_allclose(z - z[0], integral, rtol=0, atol=2e-5 * np.abs(z).max())
    central = (z[2:] - z[:-2]) / (t[2:] - t[:-2])[:, None]
    np.testing.assert_allclose(central, zd[1:-1], rtol=0, atol=1e-3 * np.abs(zd).max())


def test_same_seed_same_profile_different_seed_different_profile():
    t = np.arange(0.0, 20.0, 0.0025)
    a, _ = build("less", seed=7).posts(t)
    b, _ = build("less", seed=7).posts(t)
    c, _ = build("less", seed=8).posts(t)
    assert np.array_equal(a, b)
    assert abs(np.corrcoef(a[:, 0], c[:, 0])[0, 1]) < 0.5
    assert not np.allclose(a, c)


def test_the_road_is_periodic_and_continuous_at_its_end():
    sc = build("iso_D", seed=1)
    period = sc.options["road_length"] / sc.speed
    t = np.array([3.0, 11.0])
    np.testing.assert_allclose(sc.posts(t)[0], sc.posts(t + period)[0], atol=1e-12)
    end = np.array([period - 1e-4, period + 1e-4])
    z, zd = sc.posts(end)
    assert abs(z[1, 0] - z[0, 0]) < 2e-4 * np.abs(zd[:, 0]).max() + 1e-9
