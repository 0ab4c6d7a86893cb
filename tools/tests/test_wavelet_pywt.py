"""The firmware's lifting wavelets (firmware/dsp, through `ibb-sim wavelet`) against PyWavelets:
pywt.wavedec(..., mode='periodization') coefficients to float32 precision for haar, db2, db4 and
bior2.2 at 1-6 levels, the inverse against pywt.waverec, VisuShrink de-noising against the same
recipe written with pywt, and the streaming de-noiser's fixed delay.

Needs the host build (./tools/test builds it first); IBB_SIM overrides the binary.
"""
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import pywt
from test_sim_cli import sim_path  # noqa: E402  (one locator for ibb-sim)

ROOT = Path(__file__).resolve().parents[2]
WAVELETS = ["haar", "db2", "db4", "bior2.2"]


def run(args, values, expect_rc=0):
    text = "".join(f"{v:.9g}\n" for v in values)
    r = subprocess.run([str(sim_path()), "wavelet", *args], input=text, capture_output=True, text=True)
    assert r.returncode == expect_rc, r.stderr
    return r


def coeffs(name, levels, x):
    out = run(["--wavelet", name, "--levels", str(levels)], x).stdout.strip().splitlines()
    return [np.array([float(v) for v in line.split()]) for line in out]


def f32(x):
    return np.asarray(x, dtype=np.float32).astype(np.float64)


@pytest.mark.parametrize("name", WAVELETS)
def test_coefficients_equal_pywt_periodization(name):
    rng = np.random.default_rng(WAVELETS.index(name) + 1)  # fixed: str hashes vary per process
    for levels in range(1, 7):
        for n in (64 * 8, 64 * 3):  # 512 and a length that is not a power of two
            x = f32(rng.normal(0, 1, n) + 5 * np.sin(np.arange(n) / 9.0))
            ref = pywt.wavedec(x, name, mode="periodization", level=levels)
            got = coeffs(name, levels, x)
            assert len(got) == levels + 1
            scale = np.max(np.abs(x))
            for b, (g, r) in enumerate(zip(got, ref)):
                assert g.shape == r.shape, (name, levels, b)
                # float32 arithmetic: a few ulps of the signal's scale per level
                err = np.max(np.abs(g - r)) / scale
                assert err < 2e-6 * levels, (name, levels, n, b, err)


@pytest.mark.parametrize("name", WAVELETS)
def test_inverse_reconstructs_like_pywt_waverec(name):
    rng = np.random.default_rng(3)
    x = f32(rng.normal(0, 2, 256))
    for levels in (1, 3, 5):
        c = pywt.wavedec(x, name, mode="periodization", level=levels)
        flat = np.concatenate(c)
        out = run(["--wavelet", name, "--levels", str(levels), "--inverse"], flat).stdout.split()
        y = np.array([float(v) for v in out])
        ref = pywt.waverec(c, name, mode="periodization")
        assert np.max(np.abs(y - ref)) < 1e-5 * np.max(np.abs(x))
        assert np.max(np.abs(y - x)) < 1e-5 * np.max(np.abs(x))


def pywt_denoise(x, name, levels, mode):
    c = pywt.wavedec(x, name, mode="periodization", level=levels)
    sigma = np.median(np.abs(c[-1])) / 0.6745
    thr = sigma * np.sqrt(2 * np.log(len(x)))
    c = [c[0]] + [pywt.threshold(d, thr, mode=mode) for d in c[1:]]
    return pywt.waverec(c, name, mode="periodization"), sigma, thr


def imu_like(n, noise_mg, seed):
    """200 Hz accelerometer axis in mg: a slow manoeuvre plus white noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 200.0
    truth = 300 * np.sin(2 * np.pi * 0.3 * t) + 80 * np.tanh((t - 2.5) * 3)
    return f32(truth + rng.normal(0, noise_mg, n)), truth


@pytest.mark.parametrize("mode", ["hard", "soft"])
@pytest.mark.parametrize("name", ["db4", "haar", "bior2.2"])
def test_denoise_equals_the_pywt_recipe(name, mode):
    x, truth = imu_like(1024, 2.2, 11)
    ref, sigma, thr = pywt_denoise(x, name, 5, mode)
    r = run(["--wavelet", name, "--levels", "5", "--denoise", mode], x)
    y = np.array([float(v) for v in r.stdout.split()])
    # float32 rounding on a ~400 mg signal (a coefficient within rounding of the threshold could
    # flip and make a bigger difference; none does on this input)
    err = np.max(np.abs(y - ref)) / np.max(np.abs(x))
    assert err < 2e-6, (name, mode, err)
    c_sigma = float(r.stderr.split("sigma ")[1].split(",")[0])
    assert c_sigma == pytest.approx(sigma, rel=1e-4)
    rmse_c = np.sqrt(np.mean((y - truth) ** 2))
    rmse_py = np.sqrt(np.mean((ref - truth) ** 2))
    assert rmse_c == pytest.approx(rmse_py, rel=1e-3)


def test_hard_thresholding_lowers_white_noise_rmse():
    # algorithms.md: at 2.2 mg, db4 5 levels, hard 2.14 -> 1.52 mg; soft is worse than raw
    x, truth = imu_like(1024, 2.2, 5)
    raw = np.sqrt(np.mean((x - truth) ** 2))
    hard = np.array([float(v) for v in run(["--wavelet", "db4", "--levels", "5", "--denoise", "hard"], x).stdout.split()])
    soft = np.array([float(v) for v in run(["--wavelet", "db4", "--levels", "5", "--denoise", "soft"], x).stdout.split()])
    assert np.sqrt(np.mean((hard - truth) ** 2)) < 0.85 * raw
    assert np.sqrt(np.mean((soft - truth) ** 2)) > np.sqrt(np.mean((hard - truth) ** 2))


def test_streaming_denoiser_has_the_documented_delay():
    x, truth = imu_like(2000, 2.2, 8)
    d = 32
    r = run(["--wavelet", "db4", "--levels", "3", "--denoise", "hard", "--stream", "64", "--delay", str(d)], x)
    y = np.array([float(v) for v in r.stdout.split()])
    assert y.shape == x.shape
    # while the window fills: the raw input, delayed by the same amount
    assert np.allclose(y[d:63], x[0:63 - d], atol=1e-4)
    assert np.allclose(y[:d], x[0], atol=1e-4)
    # then: a de-noised estimate of the input d samples ago, better than the raw samples
    est, ref, raw = y[200:], truth[200 - d:-d], x[200 - d:-d]
    assert np.sqrt(np.mean((est - ref) ** 2)) < 0.9 * np.sqrt(np.mean((raw - ref) ** 2))
    # aligned with the wrong delay it is much worse: the delay is what the docs say
    assert np.sqrt(np.mean((y[200:] - truth[200:]) ** 2)) > 3 * np.sqrt(np.mean((est - ref) ** 2))


@pytest.mark.parametrize("args,values,msg", [
    (["--wavelet", "db4", "--levels", "3"], [1.0] * 12, "multiple of 2^3"),
    (["--wavelet", "db9", "--levels", "3"], [1.0] * 8, "unknown wavelet 'db9'"),
    (["--wavelet", "db4", "--levels", "0"], [1.0] * 8, "--levels: expected 1..12"),
    (["--wavelet", "db4"], [1.0] * 8, "needs --wavelet NAME and --levels L"),
    (["--wavelet", "db4", "--levels", "1", "--denoise", "medium"], [1.0] * 8, "expected hard or soft"),
    (["--wavelet", "db4", "--levels", "3", "--denoise", "hard", "--stream", "48"], [1.0] * 8, "power-of-two window"),
    (["--wavelet", "db4", "--levels", "3"], [], "multiple of 2^3"),
])
def test_bad_usage_is_one_line(args, values, msg):
    r = run(args, values, expect_rc=2)
    assert msg in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_garbage_input_names_the_line():
    r = subprocess.run([str(sim_path()), "wavelet", "--wavelet", "haar", "--levels", "1"], input="1\n2\nabc\n",
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "stdin:3: expected one finite number" in r.stderr
