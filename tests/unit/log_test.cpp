// The C native-log codec (firmware/log/ibb_log.c) against the shared vectors in tests/vectors/log/,
// which tools/ibb/make_log_vectors.py builds with the Python implementation (tools/ibb/log.py)
// and whose expectations (expected.json) follow from how each file was assembled. The Python
// twin of this test is tools/tests/test_log.py.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

extern "C" {
#include "hal/err.h"
#include "log/ibb_log.h"
}

namespace {

// ---- a minimal JSON reader (enough for expected.json) ------------------------------------------
struct Json {
    enum Kind { Null, Bool, Num, Str, Arr, Obj } kind = Null;
    bool b = false;
    std::string text;  // number literal or string value
    std::vector<Json> arr;
    std::vector<std::pair<std::string, Json>> obj;

    bool has(const std::string &k) const {
        for (const auto &kv : obj)
            if (kv.first == k) return true;
        return false;
    }
    const Json &operator[](const std::string &k) const {
        for (const auto &kv : obj)
            if (kv.first == k) return kv.second;
        throw std::runtime_error("expected.json: no key " + k);
    }
    const Json &operator[](size_t i) const { return arr.at(i); }
    bool is_null() const { return kind == Null; }
    long long i64() const { return std::stoll(text); }
    unsigned long long u64() const { return std::stoull(text); }
    double num() const { return std::strtod(text.c_str(), nullptr); }
};

class JsonParser {
  public:
    explicit JsonParser(const std::string &s) : s_(s) {}
    Json parse() {
        Json j = value();
        ws();
        if (p_ != s_.size()) fail("trailing characters");
        return j;
    }

  private:
    const std::string &s_;
    size_t p_ = 0;

    [[noreturn]] void fail(const char *what) {
        throw std::runtime_error(std::string("expected.json: ") + what + " at " + std::to_string(p_));
    }
    void ws() {
        while (p_ < s_.size() && (s_[p_] == ' ' || s_[p_] == '\n' || s_[p_] == '\r' || s_[p_] == '\t')) p_++;
    }
    bool eat(char c) {
        ws();
        if (p_ < s_.size() && s_[p_] == c) {
            p_++;
            return true;
        }
        return false;
    }
    static void utf8(std::string &out, unsigned cp) {
        if (cp < 0x80) {
            out += static_cast<char>(cp);
        } else if (cp < 0x800) {
            out += static_cast<char>(0xC0 | (cp >> 6));
            out += static_cast<char>(0x80 | (cp & 0x3F));
        } else {
            out += static_cast<char>(0xE0 | (cp >> 12));
            out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
            out += static_cast<char>(0x80 | (cp & 0x3F));
        }
    }
    std::string str() {
        if (!eat('"')) fail("string expected");
        std::string out;
        while (p_ < s_.size() && s_[p_] != '"') {
            char c = s_[p_++];
            if (c != '\\') {
                out += c;
                continue;
            }
            if (p_ >= s_.size()) fail("bad escape");
            char e = s_[p_++];
            switch (e) {
            case '"': out += '"'; break;
            case '\\': out += '\\'; break;
            case '/': out += '/'; break;
            case 'n': out += '\n'; break;
            case 'r': out += '\r'; break;
            case 't': out += '\t'; break;
            case 'b': out += '\b'; break;
            case 'f': out += '\f'; break;
            case 'u':
                if (p_ + 4 > s_.size()) fail("bad \\u");
                utf8(out, static_cast<unsigned>(std::stoul(s_.substr(p_, 4), nullptr, 16)));
                p_ += 4;
                break;
            default: fail("bad escape");
            }
        }
        if (p_ >= s_.size()) fail("unterminated string");
        p_++;
        return out;
    }
    Json value() {
        ws();
        if (p_ >= s_.size()) fail("value expected");
        Json j;
        char c = s_[p_];
        if (c == '{') {
            p_++;
            j.kind = Json::Obj;
            if (eat('}')) return j;
            do {
                std::string k = str();
                if (!eat(':')) fail("':' expected");
                j.obj.emplace_back(k, value());
            } while (eat(','));
            if (!eat('}')) fail("'}' expected");
        } else if (c == '[') {
            p_++;
            j.kind = Json::Arr;
            if (eat(']')) return j;
            do {
                j.arr.push_back(value());
            } while (eat(','));
            if (!eat(']')) fail("']' expected");
        } else if (c == '"') {
            j.kind = Json::Str;
            j.text = str();
        } else if (s_.compare(p_, 4, "true") == 0) {
            j.kind = Json::Bool;
            j.b = true;
            p_ += 4;
        } else if (s_.compare(p_, 5, "false") == 0) {
            j.kind = Json::Bool;
            p_ += 5;
        } else if (s_.compare(p_, 4, "null") == 0) {
            p_ += 4;
        } else {
            size_t q = p_;
            while (q < s_.size() && std::strchr("+-0123456789.eE", s_[q]) != nullptr) q++;
            if (q == p_) fail("bad value");
            j.kind = Json::Num;
            j.text = s_.substr(p_, q - p_);
            p_ = q;
        }
        return j;
    }
};

// ---- helpers -----------------------------------------------------------------------------------
const std::string kDir = std::string(IBB_SOURCE_DIR) + "/tests/vectors/log/";

std::vector<uint8_t> read_file(const std::string &name) {
    std::ifstream f(kDir + name, std::ios::binary);
    if (!f) throw std::runtime_error("cannot open " + kDir + name);
    return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

const Json &expected() {
    static const Json j = [] {
        std::vector<uint8_t> raw = read_file("expected.json");
        std::string s(raw.begin(), raw.end());
        return JsonParser(s).parse();
    }();
    return j;
}

std::vector<uint8_t> unhex(const std::string &h) {
    std::vector<uint8_t> out;
    for (size_t i = 0; i + 1 < h.size(); i += 2)
        out.push_back(static_cast<uint8_t>(std::stoul(h.substr(i, 2), nullptr, 16)));
    return out;
}

struct Frame {
    uint64_t offset;
    uint8_t type;
    std::vector<uint8_t> payload;
};

struct Collected {
    std::vector<Frame> frames;
};

void collect_cb(void *user, uint8_t type, const uint8_t *payload, size_t len, uint64_t off) {
    auto *c = static_cast<Collected *>(user);
    c->frames.push_back(Frame{off, type, std::vector<uint8_t>(payload, payload + len)});
}

// Feeds the records after the prologue in chunks of `chunk` bytes (0: all at once).
ibb_log_stats_t read_records(const std::vector<uint8_t> &file, size_t chunk, Collected *out) {
    static ibb_log_reader_t r;  // ~4 KB: static rather than on the test's stack
    ibb_log_reader_init(&r, IBB_LOG_FILE_HDR_LEN, collect_cb, out);
    const uint8_t *p = file.data() + IBB_LOG_FILE_HDR_LEN;
    size_t left = file.size() - IBB_LOG_FILE_HDR_LEN;
    if (chunk == 0) chunk = left;
    while (left > 0) {
        size_t n = left < chunk ? left : chunk;
        ibb_log_reader_feed(&r, p, n);
        p += n;
        left -= n;
    }
    ibb_log_reader_finish(&r);
    return r.stats;
}

std::vector<std::string> vector_names(bool readable_only) {
    std::vector<std::string> names;
    for (const auto &kv : expected()["vectors"].obj)
        if (!readable_only || kv.second["prologue"]["status"].text == "ok") names.push_back(kv.first);
    return names;
}

std::string param_name(const ::testing::TestParamInfo<std::string> &i) {
    std::string s = i.param;
    for (char &ch : s)
        if (!isalnum(static_cast<unsigned char>(ch))) ch = '_';
    return s;
}

ibb_log_imu_t imu_from_json(const Json &a) {
    ibb_log_imu_t r{};
    r.t_us = a[0].u64();
    for (int i = 0; i < 3; i++) {
        r.accel[i] = static_cast<int16_t>(a[1 + i].i64());
        r.gyro[i] = static_cast<int16_t>(a[4 + i].i64());
        r.mag[i] = static_cast<int16_t>(a[7 + i].i64());
    }
    r.temp = static_cast<int16_t>(a[10].i64());
    r.flags = static_cast<uint16_t>(a[11].i64());
    r.seq = static_cast<uint32_t>(a[12].u64());
    return r;
}

void cal_from_json(const Json &a, ibb_triad_cal_t *c) {
    for (int i = 0; i < 3; i++) {
        c->sf[i] = static_cast<float>(a[i].num());
        c->m[i] = static_cast<float>(a[3 + i].num());
        c->b[i] = static_cast<float>(a[6 + i].num());
    }
}

ibb_log_header_t header_from_json(const Json &h) {
    ibb_log_header_t o{};
    std::strncpy(o.fw_version, h["fw_version"].text.c_str(), sizeof o.fw_version);
    std::strncpy(o.device_id, h["device_id"].text.c_str(), sizeof o.device_id);
    o.epoch_hz = static_cast<uint16_t>(h["epoch_hz"].i64());
    o.accel_fs_g = static_cast<uint8_t>(h["accel_fs_g"].i64());
    o.accel_flags = static_cast<uint8_t>(h["accel_flags"].i64());
    o.accel_odr_hz = static_cast<uint16_t>(h["accel_odr_hz"].i64());
    o.gyro_fs_dps = static_cast<uint16_t>(h["gyro_fs_dps"].i64());
    o.gyro_odr_hz = static_cast<uint16_t>(h["gyro_odr_hz"].i64());
    o.mag_gain_code = static_cast<uint8_t>(h["mag_gain_code"].i64());
    o.flags = static_cast<uint8_t>(h["flags"].i64());
    o.mag_odr_dhz = static_cast<uint16_t>(h["mag_odr_dhz"].i64());
    for (int i = 0; i < 9; i++) o.mount_c_vb[i] = static_cast<float>(h["mount_c_vb"][i].num());
    o.cal_id = static_cast<uint32_t>(h["cal_id"].u64());
    cal_from_json(h["cal_accel"], &o.cal_accel);
    cal_from_json(h["cal_gyro"], &o.cal_gyro);
    cal_from_json(h["cal_mag"], &o.cal_mag);
    return o;
}

void expect_header_eq(const ibb_log_header_t &a, const ibb_log_header_t &b) {
    EXPECT_EQ(std::string(a.fw_version, strnlen(a.fw_version, 16)), std::string(b.fw_version, strnlen(b.fw_version, 16)));
    EXPECT_EQ(std::string(a.device_id, strnlen(a.device_id, 16)), std::string(b.device_id, strnlen(b.device_id, 16)));
    EXPECT_EQ(a.epoch_hz, b.epoch_hz);
    EXPECT_EQ(a.accel_fs_g, b.accel_fs_g);
    EXPECT_EQ(a.accel_flags, b.accel_flags);
    EXPECT_EQ(a.accel_odr_hz, b.accel_odr_hz);
    EXPECT_EQ(a.gyro_fs_dps, b.gyro_fs_dps);
    EXPECT_EQ(a.gyro_odr_hz, b.gyro_odr_hz);
    EXPECT_EQ(a.mag_gain_code, b.mag_gain_code);
    EXPECT_EQ(a.flags, b.flags);
    EXPECT_EQ(a.mag_odr_dhz, b.mag_odr_dhz);
    for (int i = 0; i < 9; i++) EXPECT_EQ(a.mount_c_vb[i], b.mount_c_vb[i]) << i;
    EXPECT_EQ(a.cal_id, b.cal_id);
    const ibb_triad_cal_t *ca[3] = {&a.cal_accel, &a.cal_gyro, &a.cal_mag};
    const ibb_triad_cal_t *cb[3] = {&b.cal_accel, &b.cal_gyro, &b.cal_mag};
    for (int k = 0; k < 3; k++)
        for (int i = 0; i < 3; i++) {
            EXPECT_EQ(ca[k]->sf[i], cb[k]->sf[i]);
            EXPECT_EQ(ca[k]->m[i], cb[k]->m[i]);
            EXPECT_EQ(ca[k]->b[i], cb[k]->b[i]);
        }
}

uint32_t crc32_bitwise(const uint8_t *d, size_t n) {  // the definition, one bit at a time
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) {
        c ^= d[i];
        for (int k = 0; k < 8; k++) c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : (c >> 1);
    }
    return ~c;
}

// ---- CRC -----------------------------------------------------------------------------------------

// Values computed with Python: hex(zlib.crc32(b"...")).
TEST(LogCrc, MatchesZlib) {
    auto crc = [](const std::string &s) {
        return ibb_crc32(0u, reinterpret_cast<const uint8_t *>(s.data()), s.size());
    };
    EXPECT_EQ(crc(""), 0x00000000u);                 // zlib.crc32(b"")
    EXPECT_EQ(crc("123456789"), 0xCBF43926u);        // zlib.crc32(b"123456789")
    EXPECT_EQ(crc(std::string(1, '\0')), 0xD202EF8Du);  // zlib.crc32(b"\x00")
    EXPECT_EQ(crc("The quick brown fox jumps over the lazy dog"), 0x414FA339u);
    std::vector<uint8_t> all(256);
    for (int i = 0; i < 256; i++) all[i] = static_cast<uint8_t>(i);
    EXPECT_EQ(ibb_crc32(0u, all.data(), all.size()), 0x29058C73u);  // zlib.crc32(bytes(range(256)))
    std::vector<uint8_t> ff(64, 0xFF);
    EXPECT_EQ(ibb_crc32(0u, ff.data(), ff.size()), 0x0F6187BAu);    // zlib.crc32(b"\xff" * 64)
}

TEST(LogCrc, IncrementalAndTableAgreeWithDefinition) {
    std::vector<uint8_t> all(256);
    for (int i = 0; i < 256; i++) {
        all[i] = static_cast<uint8_t>(i);
        uint8_t b = static_cast<uint8_t>(i);
        EXPECT_EQ(ibb_crc32(0u, &b, 1), crc32_bitwise(&b, 1)) << i;  // every table entry
    }
    for (size_t split = 0; split <= all.size(); split += 37) {
        uint32_t c = ibb_crc32(0u, all.data(), split);
        c = ibb_crc32(c, all.data() + split, all.size() - split);
        EXPECT_EQ(c, crc32_bitwise(all.data(), all.size())) << split;
    }
}

// ---- the shared vectors ----------------------------------------------------------------------------

class LogVector : public ::testing::TestWithParam<std::string> {};

TEST_P(LogVector, PrologueAndRecordsAsExpected) {
    const std::string name = GetParam();
    const Json &e = expected()["vectors"][name];
    std::vector<uint8_t> file = read_file(name);

    uint16_t version = 0;
    int rc = ibb_log_check_prologue(file.data(), file.size(), &version);
    const std::string status = e["prologue"]["status"].text;
    if (status == "bad_magic") {
        EXPECT_EQ(rc, IBB_EBADMSG);
        return;
    }
    if (status == "unsupported_version") {
        EXPECT_EQ(rc, IBB_ENOTSUP);
        EXPECT_EQ(version, e["prologue"]["version"].i64());
        return;
    }
    ASSERT_EQ(rc, 0);
    EXPECT_EQ(version, 1);

    const Json &st = e["stats"];
    const Json &frames = e["frames"];
    // Chunking must not change anything: byte by byte, odd sizes, a frame's size, all at once.
    for (size_t chunk : {size_t(1), size_t(2), size_t(3), size_t(7), size_t(43), size_t(64), size_t(4096), size_t(0)}) {
        SCOPED_TRACE("chunk " + std::to_string(chunk));
        Collected c;
        ibb_log_stats_t s = read_records(file, chunk, &c);
        EXPECT_EQ(s.bytes, file.size() - IBB_LOG_FILE_HDR_LEN);
        EXPECT_EQ(static_cast<long long>(file.size()), st["file_size"].i64());
        EXPECT_EQ(s.records, st["records"].i64());
        EXPECT_EQ(s.bad_records, st["bad_records"].i64());
        EXPECT_EQ(s.skipped_bytes, st["skipped_bytes"].u64());
        EXPECT_EQ(s.unknown_records, st["unknown_records"].i64());
        EXPECT_EQ(s.truncated, st["truncated"].b);
        EXPECT_EQ(s.first_error_offset, st["first_error_offset"].i64());
        ASSERT_EQ(c.frames.size(), frames.arr.size());
        for (size_t i = 0; i < c.frames.size(); i++) {
            EXPECT_EQ(c.frames[i].offset, frames[i][0].u64()) << i;
            EXPECT_EQ(c.frames[i].type, frames[i][1].i64()) << i;
            EXPECT_EQ(c.frames[i].payload.size(), frames[i][2].u64()) << i;
        }
    }

    // Decoded values.
    Collected c;
    read_records(file, 0, &c);
    std::vector<ibb_log_imu_t> imu;
    std::vector<std::pair<uint64_t, std::vector<uint8_t>>> uart;
    std::vector<std::string> notes;
    bool have_header = false;
    ibb_log_header_t hdr{};
    for (const Frame &f : c.frames) {
        switch (f.type) {
        case IBB_REC_HEADER:
            ASSERT_EQ(ibb_log_decode_header(f.payload.data(), f.payload.size(), &hdr), 0);
            have_header = true;
            break;
        case IBB_REC_IMU: {
            ibb_log_imu_t r;
            ASSERT_EQ(ibb_log_decode_imu(f.payload.data(), f.payload.size(), &r), 0);
            imu.push_back(r);
            break;
        }
        case IBB_REC_UART: {
            ASSERT_GE(f.payload.size(), 9u);
            uint64_t t = 0;
            for (int k = 7; k >= 0; k--) t = (t << 8) | f.payload[k];
            uart.emplace_back(t, std::vector<uint8_t>(f.payload.begin() + 8, f.payload.end()));
            break;
        }
        case IBB_REC_NOTE: notes.emplace_back(f.payload.begin(), f.payload.end()); break;
        default: FAIL() << "the reader delivered an unknown type";
        }
    }
    ASSERT_EQ(have_header, !e["header"].is_null());
    if (have_header) expect_header_eq(hdr, header_from_json(e["header"]));
    ASSERT_EQ(imu.size(), e["imu"].arr.size());
    for (size_t i = 0; i < imu.size(); i++) {
        ibb_log_imu_t x = imu_from_json(e["imu"][i]);
        EXPECT_EQ(imu[i].t_us, x.t_us) << i;
        for (int k = 0; k < 3; k++) {
            EXPECT_EQ(imu[i].accel[k], x.accel[k]) << i;
            EXPECT_EQ(imu[i].gyro[k], x.gyro[k]) << i;
            EXPECT_EQ(imu[i].mag[k], x.mag[k]) << i;
        }
        EXPECT_EQ(imu[i].temp, x.temp) << i;
        EXPECT_EQ(imu[i].flags, x.flags) << i;
        EXPECT_EQ(imu[i].seq, x.seq) << i;
    }
    ASSERT_EQ(uart.size(), e["uart"].arr.size());
    for (size_t i = 0; i < uart.size(); i++) {
        EXPECT_EQ(uart[i].first, e["uart"][i][0].u64());
        EXPECT_EQ(uart[i].second, unhex(e["uart"][i][1].text));
    }
    ASSERT_EQ(notes.size(), e["notes"].arr.size());
    for (size_t i = 0; i < notes.size(); i++) EXPECT_EQ(notes[i], e["notes"][i].text);
}

// C encodes the expected values; the frames must be the bytes Python wrote at the same offsets.
class LogVectorEncode : public ::testing::TestWithParam<std::string> {};

TEST_P(LogVectorEncode, CEncodingIsByteIdenticalToPython) {
    const std::string name = GetParam();
    const Json &e = expected()["vectors"][name];
    std::vector<uint8_t> file = read_file(name);
    const Json &frames = e["frames"];
    size_t n_imu = 0, n_uart = 0, n_note = 0;
    std::vector<uint8_t> out(IBB_LOG_MAX_PAYLOAD + IBB_LOG_FRAME_OVERHEAD);
    for (size_t i = 0; i < frames.arr.size(); i++) {
        size_t off = frames[i][0].u64();
        int type = static_cast<int>(frames[i][1].i64());
        size_t plen = frames[i][2].u64();
        int n = -1;
        if (type == IBB_REC_HEADER) {
            if (plen != IBB_LOG_HEADER_LEN) continue;  // a longer (future) header: not ours to write
            ibb_log_header_t h = header_from_json(e["header"]);
            n = ibb_log_encode_header(&h, out.data(), out.size());
        } else if (type == IBB_REC_IMU) {
            ibb_log_imu_t r = imu_from_json(e["imu"][n_imu++]);
            n = ibb_log_encode_imu(&r, out.data(), out.size());
        } else if (type == IBB_REC_UART) {
            const Json &u = e["uart"][n_uart++];
            std::vector<uint8_t> b = unhex(u[1].text);
            n = ibb_log_encode_uart(u[0].u64(), b.data(), b.size(), out.data(), out.size());
        } else if (type == IBB_REC_NOTE) {
            const std::string &t = e["notes"][n_note++].text;
            n = ibb_log_encode_note(t.data(), t.size(), out.data(), out.size());
        }
        ASSERT_EQ(n, static_cast<int>(plen + IBB_LOG_FRAME_OVERHEAD)) << "frame " << i;
        ASSERT_LE(off + n, file.size());
        EXPECT_EQ(std::vector<uint8_t>(out.begin(), out.begin() + n),
                  std::vector<uint8_t>(file.begin() + off, file.begin() + off + n))
            << name << " frame " << i << " type " << type;
    }
}

INSTANTIATE_TEST_SUITE_P(SharedVectors, LogVector, ::testing::ValuesIn(vector_names(false)), param_name);
INSTANTIATE_TEST_SUITE_P(SharedVectors, LogVectorEncode, ::testing::ValuesIn(vector_names(true)), param_name);

// Random damage (tests/vectors/log/damage/): the C reader must read exactly what the Python reader
// read when the generator wrote the expectations. Chunking must not matter either.
TEST(LogVectorDamage, CAgreesWithPython) {
    std::vector<uint8_t> raw = read_file("damage/expected.json");
    const Json dmg = JsonParser(std::string(raw.begin(), raw.end())).parse();
    ASSERT_GE(dmg["vectors"].obj.size(), 10u);
    for (const auto &kv : dmg["vectors"].obj) {
        const std::string &name = kv.first;
        const Json &e = kv.second;
        std::vector<uint8_t> file = read_file("damage/" + name);
        ASSERT_EQ(static_cast<long long>(file.size()), e["stats"]["file_size"].i64()) << name;
        for (size_t chunk : {size_t(1), size_t(5), size_t(0)}) {
            Collected c;
            ibb_log_stats_t s = read_records(file, chunk, &c);
            const Json &st = e["stats"];
            EXPECT_EQ(s.records, st["records"].i64()) << name << " chunk " << chunk;
            EXPECT_EQ(s.bad_records, st["bad_records"].i64()) << name << " chunk " << chunk;
            EXPECT_EQ(s.skipped_bytes, st["skipped_bytes"].u64()) << name << " chunk " << chunk;
            EXPECT_EQ(s.unknown_records, st["unknown_records"].i64()) << name << " chunk " << chunk;
            EXPECT_EQ(s.truncated, st["truncated"].b) << name << " chunk " << chunk;
            EXPECT_EQ(s.first_error_offset, st["first_error_offset"].i64()) << name << " chunk " << chunk;
            ASSERT_EQ(c.frames.size(), e["frames"].arr.size()) << name;
            for (size_t i = 0; i < c.frames.size(); i++) {
                EXPECT_EQ(c.frames[i].offset, e["frames"][i][0].u64()) << name << " frame " << i;
                EXPECT_EQ(c.frames[i].type, e["frames"][i][1].i64()) << name << " frame " << i;
                EXPECT_EQ(c.frames[i].payload.size(), e["frames"][i][2].u64()) << name << " frame " << i;
            }
        }
    }
}

TEST(LogPrologue, WriteThenCheck) {
    uint8_t b[IBB_LOG_FILE_HDR_LEN];
    EXPECT_EQ(ibb_log_write_prologue(b, sizeof b - 1), 0u);
    ASSERT_EQ(ibb_log_write_prologue(b, sizeof b), IBB_LOG_FILE_HDR_LEN);
    std::vector<uint8_t> clean = read_file("clean.ibb");
    EXPECT_EQ(0, std::memcmp(b, clean.data(), IBB_LOG_FILE_HDR_LEN));
    uint16_t v = 0;
    EXPECT_EQ(ibb_log_check_prologue(b, sizeof b, &v), 0);
    EXPECT_EQ(ibb_log_check_prologue(b, sizeof b - 1, &v), IBB_EBADMSG);  // cut short
    EXPECT_EQ(ibb_log_check_prologue(nullptr, 0, &v), IBB_EBADMSG);
    b[8] = 3;
    EXPECT_EQ(ibb_log_check_prologue(b, sizeof b, &v), IBB_ENOTSUP);
    EXPECT_EQ(v, 3);
}

// ---- encoder and decoder contracts ---------------------------------------------------------------

TEST(LogEncode, RejectsBadSizesAndSmallBuffers) {
    uint8_t out[IBB_LOG_MAX_PAYLOAD + IBB_LOG_FRAME_OVERHEAD + 8];
    static uint8_t big[IBB_LOG_MAX_PAYLOAD + 1];
    ibb_log_imu_t r{};
    EXPECT_EQ(ibb_log_encode_imu(&r, out, IBB_LOG_IMU_LEN + IBB_LOG_FRAME_OVERHEAD - 1), IBB_ENOSPC);
    EXPECT_EQ(ibb_log_encode_imu(&r, out, IBB_LOG_IMU_LEN + IBB_LOG_FRAME_OVERHEAD), 43);
    ibb_log_header_t h;
    ibb_log_header_default(&h);
    EXPECT_EQ(ibb_log_encode_header(&h, out, 204), IBB_ENOSPC);
    EXPECT_EQ(ibb_log_encode_header(&h, out, 205), 205);
    EXPECT_EQ(ibb_log_encode_uart(1, big, 0, out, sizeof out), IBB_EINVAL);
    EXPECT_EQ(ibb_log_encode_uart(1, big, IBB_LOG_UART_MAX + 1, out, sizeof out), IBB_EINVAL);
    EXPECT_EQ(ibb_log_encode_uart(1, big, IBB_LOG_UART_MAX, out, sizeof out), 4105);
    EXPECT_EQ(ibb_log_frame(4, big, IBB_LOG_MAX_PAYLOAD + 1, out, sizeof out), IBB_EINVAL);
    EXPECT_EQ(ibb_log_frame(4, big, IBB_LOG_MAX_PAYLOAD, out, sizeof out), 4105);
    EXPECT_EQ(ibb_log_frame(4, nullptr, 0, out, sizeof out), 9);  // an empty payload is a valid frame
}

TEST(LogDecode, RejectsWrongPayloadSizes) {
    uint8_t p[IBB_LOG_HEADER_LEN + 4] = {0};
    ibb_log_imu_t r;
    ibb_log_header_t h;
    EXPECT_EQ(ibb_log_decode_imu(p, 33, &r), IBB_EBADMSG);
    EXPECT_EQ(ibb_log_decode_imu(p, 35, &r), IBB_EBADMSG);
    EXPECT_EQ(ibb_log_decode_imu(p, 34, &r), 0);
    EXPECT_EQ(ibb_log_decode_header(p, IBB_LOG_HEADER_LEN - 1, &h), IBB_EBADMSG);
    EXPECT_EQ(ibb_log_decode_header(p, IBB_LOG_HEADER_LEN, &h), 0);
    EXPECT_EQ(ibb_log_decode_header(p, sizeof p, &h), 0);  // later versions append fields
}

TEST(LogHeader, DefaultsAreTheFirmwareDefaults) {
    ibb_log_header_t h;
    ibb_log_header_default(&h);
    EXPECT_EQ(std::string(h.fw_version), std::string("ibb ") + IBB_FW_VERSION);
    EXPECT_EQ(h.device_id[0], '\0');
    EXPECT_EQ(h.epoch_hz, 200);
    EXPECT_EQ(h.accel_fs_g, 8);
    EXPECT_EQ(h.accel_flags, 1);
    EXPECT_EQ(h.accel_odr_hz, 400);
    EXPECT_EQ(h.gyro_fs_dps, 500);
    EXPECT_EQ(h.gyro_odr_hz, 380);
    EXPECT_EQ(h.mag_gain_code, 1);
    EXPECT_EQ(h.flags, IBB_HDR_MAG_PRESENT | IBB_HDR_TEMP_PRESENT | IBB_HDR_GNSS_PRESENT);
    EXPECT_EQ(h.mag_odr_dhz, 2200);
    for (int i = 0; i < 9; i++) EXPECT_EQ(h.mount_c_vb[i], (i % 4 == 0) ? 1.0f : 0.0f);
    EXPECT_EQ(h.cal_id, 0u);
    for (int i = 0; i < 3; i++) {
        EXPECT_EQ(h.cal_accel.sf[i], 1.0f);
        EXPECT_EQ(h.cal_gyro.m[i], 0.0f);
        EXPECT_EQ(h.cal_mag.b[i], 0.0f);
    }
}

// A maximum-size frame fed one byte at a time: the reader's buffer holds exactly one.
TEST(LogReader, MaxSizeFrameByteByByte) {
    static uint8_t stream[3 * (IBB_LOG_MAX_PAYLOAD + IBB_LOG_FRAME_OVERHEAD)];
    static uint8_t text[IBB_LOG_MAX_PAYLOAD];
    for (size_t i = 0; i < sizeof text; i++) text[i] = static_cast<uint8_t>('a' + i % 26);
    text[100] = IBB_LOG_SYNC0;  // sync-like bytes inside a payload must not matter
    text[101] = IBB_LOG_SYNC1;
    size_t n = 0;
    int k = ibb_log_frame(IBB_REC_NOTE, text, sizeof text, stream + n, sizeof stream - n);
    ASSERT_EQ(k, 4105);
    n += static_cast<size_t>(k);
    k = ibb_log_encode_uart(77, text, IBB_LOG_UART_MAX, stream + n, sizeof stream - n);
    ASSERT_EQ(k, 4105);
    n += static_cast<size_t>(k);
    std::vector<uint8_t> file(IBB_LOG_FILE_HDR_LEN, 0);
    file.insert(file.end(), stream, stream + n);
    Collected c;
    ibb_log_stats_t s = read_records(file, 1, &c);
    ASSERT_EQ(c.frames.size(), 2u);
    EXPECT_EQ(s.bad_records, 0u);
    EXPECT_EQ(s.skipped_bytes, 0u);
    EXPECT_EQ(c.frames[0].payload, std::vector<uint8_t>(text, text + sizeof text));
    EXPECT_EQ(c.frames[1].offset, IBB_LOG_FILE_HDR_LEN + 4105u);
    EXPECT_EQ(c.frames[1].payload.size(), 8u + IBB_LOG_UART_MAX);
}

// Random damage to the clean vector: never a crash, chunking never matters, and every byte is
// accounted for (in a good frame or skipped).
TEST(LogReader, RandomDamageIsAccountedFor) {
    const std::vector<uint8_t> clean = read_file("clean.ibb");
    uint32_t lcg = 12345u;
    auto rnd = [&lcg](uint32_t m) {
        lcg = lcg * 1664525u + 1013904223u;
        return (lcg >> 8) % m;
    };
    for (int trial = 0; trial < 300; trial++) {
        std::vector<uint8_t> f = clean;
        int edits = 1 + static_cast<int>(rnd(4));
        for (int k = 0; k < edits; k++) {
            size_t pos = IBB_LOG_FILE_HDR_LEN + rnd(static_cast<uint32_t>(f.size() - IBB_LOG_FILE_HDR_LEN));
            switch (rnd(4)) {
            case 0: f[pos] ^= static_cast<uint8_t>(1u << rnd(8)); break;
            case 1: f.insert(f.begin() + static_cast<long>(pos), static_cast<uint8_t>(rnd(256))); break;
            case 2: f.erase(f.begin() + static_cast<long>(pos)); break;
            default: f.resize(pos); break;
            }
            if (f.size() <= IBB_LOG_FILE_HDR_LEN) f = clean;
        }
        Collected whole;
        ibb_log_stats_t a = read_records(f, 0, &whole);
        Collected pieces;
        ibb_log_stats_t b = read_records(f, 1 + rnd(50), &pieces);
        ASSERT_EQ(a.records, b.records) << trial;
        ASSERT_EQ(a.bad_records, b.bad_records) << trial;
        ASSERT_EQ(a.skipped_bytes, b.skipped_bytes) << trial;
        ASSERT_EQ(a.truncated, b.truncated) << trial;
        ASSERT_EQ(a.first_error_offset, b.first_error_offset) << trial;
        ASSERT_EQ(whole.frames.size(), pieces.frames.size()) << trial;
        uint64_t framed = 0;
        for (const Frame &fr : whole.frames) framed += fr.payload.size() + IBB_LOG_FRAME_OVERHEAD;
        ASSERT_EQ(a.unknown_records, 0u);
        EXPECT_EQ(framed + a.skipped_bytes, f.size() - IBB_LOG_FILE_HDR_LEN) << trial;
        if (a.bad_records == 0) EXPECT_EQ(a.first_error_offset, -1);
        else EXPECT_GE(a.first_error_offset, static_cast<int64_t>(IBB_LOG_FILE_HDR_LEN));
    }
}

}  // namespace
