#include "dicom/write/srgb_profile.hpp"

#include <cmath>
#include <string_view>

namespace scalestain {
namespace {

// ICC profiles are big-endian throughout.
void be32(std::vector<std::uint8_t>& out, std::uint32_t v) {
    for (int shift = 24; shift >= 0; shift -= 8) out.push_back(std::uint8_t(v >> shift));
}
void be16(std::vector<std::uint8_t>& out, std::uint16_t v) {
    out.push_back(std::uint8_t(v >> 8));
    out.push_back(std::uint8_t(v));
}
void signature(std::vector<std::uint8_t>& out, std::string_view four) {
    for (char c : four) out.push_back(std::uint8_t(c));
}
std::uint32_t s15fixed16(double v) { return std::uint32_t(std::int32_t(std::lround(v * 65536.0))); }

struct Xyz {
    double x, y, z;
};
constexpr Xyz kD50{0.9642, 1.0, 0.8249};
// sRGB primaries adapted to D50 (the values of the IEC 61966-2-1 reference profile).
constexpr Xyz kRed{0.4360747, 0.2225045, 0.0139322};
constexpr Xyz kGreen{0.3850649, 0.7168786, 0.0971045};
constexpr Xyz kBlue{0.1430804, 0.0606169, 0.7141733};

void xyz_tag(std::vector<std::uint8_t>& out, const Xyz& v) {
    signature(out, "XYZ ");
    be32(out, 0);
    be32(out, s15fixed16(v.x));
    be32(out, s15fixed16(v.y));
    be32(out, s15fixed16(v.z));
}

constexpr std::string_view kDescription = "sRGB IEC61966-2.1";

void description_tag(std::vector<std::uint8_t>& out) {
    signature(out, "desc");
    be32(out, 0);
    be32(out, std::uint32_t(kDescription.size() + 1));
    signature(out, kDescription);
    out.push_back(0);
    be32(out, 0);                  // Unicode language code
    be32(out, 0);                  // Unicode count
    be16(out, 0);                  // ScriptCode code
    out.push_back(0);              // ScriptCode count
    out.insert(out.end(), 67, 0);  // ScriptCode description
}

void text_tag(std::vector<std::uint8_t>& out, std::string_view text) {
    signature(out, "text");
    be32(out, 0);
    signature(out, text);
    out.push_back(0);
}

// The sRGB transfer function, linear segment included, sampled uniformly over [0, 1].
void curve_tag(std::vector<std::uint8_t>& out) {
    constexpr int kPoints = 1024;
    signature(out, "curv");
    be32(out, 0);
    be32(out, kPoints);
    for (int i = 0; i < kPoints; ++i) {
        const double v = double(i) / (kPoints - 1);
        const double linear = v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
        be16(out, std::uint16_t(std::lround(linear * 65535.0)));
    }
}

}  // namespace

std::vector<std::uint8_t> srgb_icc_profile() {
    struct Tag {
        std::string_view signature;
        std::vector<std::uint8_t> data;
    };
    std::vector<Tag> tags;
    const auto add = [&](std::string_view sig, auto&& fill) {
        Tag tag{sig, {}};
        fill(tag.data);
        tags.push_back(std::move(tag));
    };
    add("desc", [](auto& d) { description_tag(d); });
    add("cprt", [](auto& d) { text_tag(d, "No copyright, use freely"); });
    add("wtpt", [](auto& d) { xyz_tag(d, kD50); });
    add("rXYZ", [](auto& d) { xyz_tag(d, kRed); });
    add("gXYZ", [](auto& d) { xyz_tag(d, kGreen); });
    add("bXYZ", [](auto& d) { xyz_tag(d, kBlue); });
    add("rTRC", [](auto& d) { curve_tag(d); });
    // gTRC and bTRC share rTRC's data, which ICC allows.
    const std::string_view shared_curves[] = {"gTRC", "bTRC"};

    const std::size_t table_bytes = 4 + 12 * (tags.size() + 2);
    std::vector<std::size_t> offsets;
    std::size_t end = 128 + table_bytes;
    for (const Tag& tag : tags) {
        offsets.push_back(end);
        end += (tag.data.size() + 3) / 4 * 4;  // tags start on 4-byte boundaries
    }

    std::vector<std::uint8_t> out;
    be32(out, std::uint32_t(end));
    be32(out, 0);           // preferred CMM
    be32(out, 0x02100000);  // version 2.1.0
    signature(out, "mntr");
    signature(out, "RGB ");
    signature(out, "XYZ ");
    for (std::uint16_t v : {2024, 1, 1, 0, 0, 0}) be16(out, v);
    signature(out, "acsp");
    out.resize(64, 0);  // platform, flags, manufacturer, model, attributes
    be32(out, 0);       // perceptual rendering intent
    be32(out, s15fixed16(kD50.x));
    be32(out, s15fixed16(kD50.y));
    be32(out, s15fixed16(kD50.z));
    out.resize(128, 0);

    be32(out, std::uint32_t(tags.size() + 2));
    for (std::size_t i = 0; i < tags.size(); ++i) {
        signature(out, tags[i].signature);
        be32(out, std::uint32_t(offsets[i]));
        be32(out, std::uint32_t(tags[i].data.size()));
    }
    const std::size_t curve = tags.size() - 1;
    for (std::string_view sig : shared_curves) {
        signature(out, sig);
        be32(out, std::uint32_t(offsets[curve]));
        be32(out, std::uint32_t(tags[curve].data.size()));
    }
    for (const Tag& tag : tags) {
        out.insert(out.end(), tag.data.begin(), tag.data.end());
        out.resize((out.size() + 3) / 4 * 4, 0);
    }
    return out;
}

}  // namespace scalestain
