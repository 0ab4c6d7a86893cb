// Lifting wavelets (firmware/dsp) against direct circular filtering with the published filters
// (Daubechies 1992 table 6.1 db2/db4, LeGall 5/3 = CDF 2.2, Haar; pywt's dec_lo/dec_hi order and
// its 'periodization' indexing cA[n] = sum_k h[k] x[(2n + F/2 - k) mod N]), perfect reconstruction,
// Parseval for the orthogonal ones, the median and thresholds, and the streaming de-noiser.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

extern "C" {
#include "dsp/denoise.h"
#include "dsp/wavelet.h"
#include "dsp/wl_stream.h"
#include "hal/err.h"
}

namespace {

struct Filters {
    std::vector<double> lo, hi;
};

Filters filters(wl_kind_t w)
{
    const double r2 = std::sqrt(2.0), r3 = std::sqrt(3.0);
    switch (w) {
    case WL_HAAR:
        return {{1 / r2, 1 / r2}, {-1 / r2, 1 / r2}};
    case WL_DB2: {  // closed form (1 +- sqrt3)/(4 sqrt2), (3 +- sqrt3)/(4 sqrt2)
        const double a = (1 - r3) / (4 * r2), b = (3 - r3) / (4 * r2), c = (3 + r3) / (4 * r2), d = (1 + r3) / (4 * r2);
        return {{a, b, c, d}, {-d, c, -b, a}};
    }
    case WL_DB4: {
        const std::vector<double> lo = {-0.010597401785069032, 0.0328830116668852,  0.030841381835560764,
                                        -0.18703481171909309,  -0.027983769416859854, 0.6308807679298589,
                                        0.7148465705529157,    0.2303778133088965};
        std::vector<double> hi(8);
        for (int k = 0; k < 8; k++) hi[k] = (k % 2 ? 1 : -1) * lo[7 - k];  // quadrature mirror
        return {lo, hi};
    }
    case WL_BIOR22:
    default: {  // LeGall 5/3 analysis filters, normalised as pywt bior2.2
        const double s = r2 / 8;
        return {{0, -s, 2 * s, 6 * s, 2 * s, -s}, {0, 2 * s, -4 * s, 2 * s, 0, 0}};
    }
    }
}

void direct_dwt(const Filters &f, const std::vector<double> &x, std::vector<double> &a, std::vector<double> &d)
{
    const size_t n = x.size(), F = f.lo.size();
    a.assign(n / 2, 0.0);
    d.assign(n / 2, 0.0);
    for (size_t m = 0; m < n / 2; m++) {
        for (size_t k = 0; k < F; k++) {
            const long idx = ((long)(2 * m + F / 2) - (long)k) % (long)n;
            const double v = x[(size_t)((idx + (long)n) % (long)n)];
            a[m] += f.lo[k] * v;
            d[m] += f.hi[k] * v;
        }
    }
}

std::vector<float> random_signal(size_t n, unsigned seed)
{
    std::mt19937 rng(seed);
    std::normal_distribution<float> nd(0.0f, 1.0f);
    std::vector<float> x(n);
    for (size_t i = 0; i < n; i++) x[i] = nd(rng) + 3.0f * std::sin(0.1f * (float)i);
    return x;
}

const wl_kind_t kAll[] = {WL_HAAR, WL_DB2, WL_DB4, WL_BIOR22};

}  // namespace

TEST(Wavelet, MatchesDirectCircularFilteringAtEveryLevel)
{
    for (wl_kind_t w : kAll) {
        const Filters f = filters(w);
        for (int L = 1; L <= 5; L++) {
            std::vector<float> x = random_signal(256, 10 + L);
            std::vector<double> ref(x.begin(), x.end());
            std::vector<float> buf = x;
            ASSERT_EQ(wl_forward(w, buf.data(), buf.size(), L), 0);
            std::vector<float> packed(buf.size());
            wl_pack(buf.data(), buf.size(), L, packed.data());
            // reference: pywt order [cA_L, cD_L, ..., cD_1] by repeated direct filtering
            std::vector<std::vector<double>> details;
            std::vector<double> a = ref, cA, cD;
            for (int l = 0; l < L; l++) {
                direct_dwt(f, a, cA, cD);
                details.push_back(cD);
                a = cA;
            }
            std::vector<double> expect = a;
            for (int l = L - 1; l >= 0; l--) expect.insert(expect.end(), details[l].begin(), details[l].end());
            ASSERT_EQ(expect.size(), packed.size());
            for (size_t i = 0; i < expect.size(); i++)
                ASSERT_NEAR(packed[i], expect[i], 2e-5 * (1 + std::abs(expect[i]))) << wl_name(w) << " L" << L << " i" << i;
        }
    }
}

TEST(Wavelet, PerfectReconstructionAndParseval)
{
    for (wl_kind_t w : kAll) {
        for (int L = 1; L <= 6; L++) {
            std::vector<float> x = random_signal(384, 3 * L);  // 384 = 3 * 2^7: not a power of two
            std::vector<float> y = x;
            ASSERT_EQ(wl_forward(w, y.data(), y.size(), L), 0);
            double e_in = 0, e_out = 0;
            for (size_t i = 0; i < x.size(); i++) {
                e_in += (double)x[i] * (double)x[i];
                e_out += (double)y[i] * (double)y[i];
            }
            if (w != WL_BIOR22) {
                EXPECT_NEAR(e_out / e_in, 1.0, 1e-5) << wl_name(w);  // orthonormal
            }
            ASSERT_EQ(wl_inverse(w, y.data(), y.size(), L), 0);
            for (size_t i = 0; i < x.size(); i++) ASSERT_NEAR(y[i], x[i], 1e-5f * 8) << wl_name(w) << " L" << L;
            std::vector<float> p(y.size()), q(y.size());
            wl_pack(x.data(), x.size(), L, p.data());
            wl_unpack(p.data(), p.size(), L, q.data());
            EXPECT_EQ(q, x);
        }
    }
}

TEST(Wavelet, NamesAndBadArguments)
{
    wl_kind_t w;
    EXPECT_EQ(wl_from_name("bior2.2", &w), 0);
    EXPECT_EQ(w, WL_BIOR22);
    EXPECT_EQ(wl_from_name("d4", &w), 0);
    EXPECT_EQ(w, WL_DB2);  // Daubechies-Sweldens D4 is pywt's db2 (4 taps)
    EXPECT_EQ(wl_from_name("db3", &w), IBB_EINVAL);
    EXPECT_EQ(wl_from_name(nullptr, &w), IBB_EINVAL);
    EXPECT_STREQ(wl_name(WL_DB4), "db4");
    float x[12] = {};
    EXPECT_EQ(wl_forward(WL_DB4, x, 12, 3), IBB_EINVAL);  // 12 is not a multiple of 8
    EXPECT_EQ(wl_forward(WL_DB4, x, 12, 2), 0);
    EXPECT_EQ(wl_forward(WL_DB4, x, 12, 0), IBB_EINVAL);
    EXPECT_EQ(wl_forward(WL_DB4, nullptr, 12, 1), IBB_EINVAL);
    EXPECT_EQ(wl_inverse((wl_kind_t)9, x, 12, 1), IBB_EINVAL);
    EXPECT_EQ(wl_check(0, 1), IBB_EINVAL);
}

TEST(Denoise, MedianMatchesNthElement)
{
    std::mt19937 rng(1);
    std::normal_distribution<float> nd;
    for (size_t n : {1u, 2u, 3u, 10u, 11u, 64u, 257u}) {
        for (int rep = 0; rep < 20; rep++) {
            std::vector<float> v(n);
            for (float &e : v) e = nd(rng);
            if (rep == 0 && n > 3) std::fill(v.begin(), v.begin() + n / 2, 0.5f);  // ties
            std::vector<float> a(v.size());
            std::transform(v.begin(), v.end(), a.begin(), [](float e) { return std::fabs(e); });
            std::sort(a.begin(), a.end());
            const float expect = n % 2 ? a[n / 2] : 0.5f * (a[n / 2 - 1] + a[n / 2]);
            EXPECT_FLOAT_EQ(wl_median_abs(v.data(), n), expect) << n;
        }
    }
}

TEST(Denoise, ThresholdsAndUniversalThreshold)
{
    EXPECT_NEAR(wl_universal_threshold(1.0f, 1024), std::sqrt(2 * std::log(1024.0)), 1e-5);
    // one level over 4 samples: details at odd positions, approximation at even ones untouched
    float x[4] = {5.0f, 0.5f, -7.0f, -2.0f};
    float y[4];
    std::copy(x, x + 4, y);
    wl_threshold(y, 4, 1, 1.0f, WL_THRESH_HARD);
    EXPECT_EQ(y[0], 5.0f);
    EXPECT_EQ(y[1], 0.0f);
    EXPECT_EQ(y[2], -7.0f);
    EXPECT_EQ(y[3], -2.0f);
    std::copy(x, x + 4, y);
    wl_threshold(y, 4, 1, 1.0f, WL_THRESH_SOFT);
    EXPECT_EQ(y[1], 0.0f);
    EXPECT_EQ(y[3], -1.0f);
    float z[4] = {0, 1.0f, 0, -1.0f};  // |c| == T is kept by hard (pywt: only |c| < T goes)
    wl_threshold(z, 4, 1, 1.0f, WL_THRESH_HARD);
    EXPECT_EQ(z[1], 1.0f);
    wl_thresh_t m;
    EXPECT_EQ(wl_thresh_from_name("soft", &m), 0);
    EXPECT_EQ(m, WL_THRESH_SOFT);
    EXPECT_EQ(wl_thresh_from_name("Hard", &m), IBB_EINVAL);
}

TEST(Denoise, MadSigmaOfWhiteNoise)
{
    std::mt19937 rng(4);
    std::normal_distribution<float> nd(0.0f, 0.03f);
    std::vector<float> x(4096), scratch(2048);
    for (float &e : x) e = nd(rng);
    float sigma = 0, thr = 0;
    ASSERT_EQ(wl_denoise(WL_DB4, x.data(), x.size(), 4, WL_THRESH_HARD, 0.0f, scratch.data(), &sigma, &thr), 0);
    EXPECT_NEAR(sigma, 0.03f, 0.0015f);
    EXPECT_NEAR(thr, (double)sigma * std::sqrt(2 * std::log(4096.0)), 1e-5);
    EXPECT_EQ(wl_denoise(WL_DB4, x.data(), x.size(), 4, WL_THRESH_HARD, 0.0f, nullptr, nullptr, nullptr), IBB_EINVAL);
}

TEST(Stream, ConfigurationAndConstantDelay)
{
    static wls_t s;
    wls_config_t c;
    wls_default_config(&c);
    EXPECT_EQ(wls_init(&s, &c), 0);
    EXPECT_FLOAT_EQ(wls_delay_s(&s, 200.0f), 0.08f);
    wls_config_t bad = c;
    bad.window = 48;
    EXPECT_EQ(wls_init(&s, &bad), IBB_EINVAL);
    bad = c;
    bad.delay = 64;
    EXPECT_EQ(wls_init(&s, &bad), IBB_EINVAL);
    bad = c;
    bad.window = 256;
    EXPECT_EQ(wls_init(&s, &bad), IBB_EINVAL);  // > WLS_MAX_WINDOW
    bad = c;
    bad.levels = 7;  // 2^7 > 64
    EXPECT_EQ(wls_init(&s, &bad), IBB_EINVAL);
    // a noise-free step: once the window is full the output is the input of `delay` epochs ago
    c.sigma = 1e-6f;
    ASSERT_EQ(wls_init(&s, &c), 0);
    std::vector<float> in(400), out(400);
    for (int i = 0; i < 400; i++) in[i] = i < 200 ? 0.0f : 1.0f;
    for (int i = 0; i < 400; i++) {
        const int rc = wls_push(&s, in[i], &out[i]);
        EXPECT_EQ(rc, i >= 63 ? 1 : 0) << i;
    }
    for (int i = 20; i < 400; i++) EXPECT_NEAR(out[i], in[i - 16], 1e-4) << i;
    float o;
    EXPECT_EQ(wls_push(&s, NAN, &o), IBB_EINVAL);
}
