#include "pipeline/stain_matrix.hpp"

#include <charconv>
#include <cmath>
#include <utility>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

// Rows are unit vectors, so |det| <= 1; below this the inverse amplifies 8-bit noise beyond any use.
constexpr double kMinDeterminant = 1e-6;

char ascii_lower(char c) noexcept { return (c >= 'A' && c <= 'Z') ? char(c - 'A' + 'a') : c; }

double length(const Vec3& v) noexcept { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

Vec3 scaled(const Vec3& v, double s) noexcept { return {v[0] * s, v[1] * s, v[2] * s}; }

Vec3 squares_complement(const Vec3& a, const Vec3& b) noexcept {
    Vec3 c{};
    for (int k = 0; k < 3; ++k) {
        const double rest = 1.0 - a[k] * a[k] - b[k] * b[k];
        c[k] = rest > 0.0 ? std::sqrt(rest) : 0.0;
    }
    return c;
}

Vec3 cross(const Vec3& a, const Vec3& b) noexcept {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

double determinant(const Mat3& m) noexcept {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

// Adjugate over determinant: exact enough for unit rows and needs no pivoting logic.
Mat3 inverted(const Mat3& m, double det) noexcept {
    Mat3 r{};
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            // Cofactor of m[j][i] (transposed), via cyclic indices so the sign comes out right.
            const int j1 = (j + 1) % 3, j2 = (j + 2) % 3, i1 = (i + 1) % 3, i2 = (i + 2) % 3;
            r[i][j] = (m[j1][i1] * m[j2][i2] - m[j1][i2] * m[j2][i1]) / det;
        }
    }
    return r;
}

std::string vector_text(const Vec3& v) {
    return std::to_string(v[0]) + "," + std::to_string(v[1]) + "," + std::to_string(v[2]);
}

void check_name(const std::string& name) {
    if (name.empty()) throw Error(ErrorCode::InvalidArgument, "stain vector with an empty name");
    if (name.find_first_of(":;,") != std::string::npos)
        throw Error(ErrorCode::InvalidArgument, "stain name '" + name + "' contains ':', ';' or ','");
}

Vec3 normalised_od(const StainVector& s) {
    for (double x : s.od) {
        if (!std::isfinite(x) || x < 0.0)
            throw Error(
                ErrorCode::InvalidArgument,
                "stain '" + s.name + "' has an OD component that is negative or not finite: " + vector_text(s.od));
    }
    const double len = length(s.od);
    if (len == 0.0) throw Error(ErrorCode::InvalidArgument, "stain '" + s.name + "' has a zero OD vector");
    return scaled(s.od, 1.0 / len);
}

std::string_view trimmed(std::string_view s) noexcept {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
    return s;
}

double parse_number(std::string_view token, std::string_view part) {
    token = trimmed(token);
    double value = 0.0;
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (token.empty() || ec != std::errc() || end != token.data() + token.size())
        throw Error(ErrorCode::InvalidArgument,
                    "stain vector '" + std::string(part) + "': '" + std::string(token) + "' is not a number");
    return value;
}

StainVector parse_stain(std::string_view part) {
    const std::size_t colon = part.find(':');
    if (colon == std::string_view::npos)
        throw Error(ErrorCode::InvalidArgument,
                    "stain vector '" + std::string(part) + "' is not of the form name:r,g,b");
    StainVector stain{std::string(trimmed(part.substr(0, colon))), {}};
    std::string_view rest = part.substr(colon + 1);
    for (int k = 0; k < 3; ++k) {
        const std::size_t comma = rest.find(',');
        if ((k < 2) != (comma != std::string_view::npos))
            throw Error(ErrorCode::InvalidArgument,
                        "stain vector '" + std::string(part) + "' needs exactly three components r,g,b");
        stain.od[k] = parse_number(rest.substr(0, comma), part);
        if (comma != std::string_view::npos) rest = rest.substr(comma + 1);
    }
    return stain;
}

}  // namespace

bool stain_name_equals(std::string_view a, std::string_view b) noexcept {
    if (a.size() != b.size()) return false;
    for (std::size_t i = 0; i < a.size(); ++i) {
        if (ascii_lower(a[i]) != ascii_lower(b[i])) return false;
    }
    return true;
}

StainMatrix::StainMatrix(std::vector<StainVector> stains, ThirdVector completion) {
    if (stains.size() != 2 && stains.size() != 3)
        throw Error(ErrorCode::InvalidArgument,
                    "a stain matrix needs 2 or 3 stain vectors, got " + std::to_string(stains.size()));
    for (std::size_t i = 0; i < stains.size(); ++i) {
        check_name(stains[i].name);
        for (std::size_t j = 0; j < i; ++j) {
            if (stain_name_equals(stains[i].name, names_[j]))
                throw Error(ErrorCode::InvalidArgument, "stain name '" + stains[i].name + "' is given twice");
        }
        rows_[i] = normalised_od(stains[i]);
        names_[i] = std::move(stains[i].name);
    }
    given_count_ = int(stains.size());
    if (given_count_ == 2) {
        if (stain_name_equals(names_[0], kResidualChannel) || stain_name_equals(names_[1], kResidualChannel))
            throw Error(ErrorCode::InvalidArgument,
                        "'" + std::string(kResidualChannel) + "' names the completed third channel");
        const Vec3 third = completion == ThirdVector::CrossProduct ? cross(rows_[0], rows_[1])
                                                                   : squares_complement(rows_[0], rows_[1]);
        const double len = length(third);
        if (len == 0.0)
            throw Error(ErrorCode::InvalidArgument,
                        "stain vectors '" + names_[0] + "' and '" + names_[1] + "' are parallel");
        rows_[2] = scaled(third, 1.0 / len);
        names_[2] = std::string(kResidualChannel);
    }
    const double det = determinant(rows_);
    if (!(std::abs(det) >= kMinDeterminant))
        throw Error(ErrorCode::InvalidArgument, "stain matrix of '" + names_[0] + "', '" + names_[1] + "', '" +
                                                    names_[2] + "' is singular (determinant " + std::to_string(det) +
                                                    "): the vectors are linearly dependent");
    inverse_ = inverted(rows_, det);
}

Vec3 StainMatrix::inverse_column(std::size_t channel) const noexcept {
    return {inverse_[0][channel], inverse_[1][channel], inverse_[2][channel]};
}

std::size_t StainMatrix::channel_index(std::string_view name) const {
    for (std::size_t i = 0; i < names_.size(); ++i) {
        if (stain_name_equals(names_[i], name)) return i;
    }
    throw Error(ErrorCode::NotFound, "no stain channel '" + std::string(name) + "'; channels are " + names_[0] + ", " +
                                         names_[1] + ", " + names_[2]);
}

Rgb8 StainMatrix::display_colour(std::size_t channel) const noexcept {
    const Vec3& od = rows_[channel];
    auto transmitted = [](double x) { return std::uint8_t(std::lround(255.0 * std::pow(10.0, -kDisplayOd * x))); };
    return {transmitted(od[0]), transmitted(od[1]), transmitted(od[2])};
}

StainMatrix parse_stain_matrix(std::string_view text, ThirdVector completion) {
    std::vector<StainVector> stains;
    std::string_view rest = text;
    while (true) {
        const std::size_t semicolon = rest.find(';');
        stains.push_back(parse_stain(rest.substr(0, semicolon)));
        if (semicolon == std::string_view::npos) break;
        rest = rest.substr(semicolon + 1);
    }
    return StainMatrix(std::move(stains), completion);
}

}  // namespace scalestain
