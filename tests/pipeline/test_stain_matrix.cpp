#include "pipeline/stain_matrix.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "error_code.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

constexpr double kTol = 1e-9;

using test::code_of;
using test::message_of;

void expect_vec(const Vec3& actual, const Vec3& expected, double tol = kTol) {
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(actual[k], expected[k], tol) << "component " << k;
}

void expect_inverse_is_inverse(const StainMatrix& m) {
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            double sum = 0.0;
            for (int k = 0; k < 3; ++k) sum += m.inverse()[i][k] * m.rows()[k][j];
            EXPECT_NEAR(sum, i == j ? 1.0 : 0.0, 1e-12) << i << "," << j;
        }
    }
}

StainMatrix h_dab(ThirdVector completion) {
    return StainMatrix({{"hematoxylin", {0.650, 0.704, 0.286}}, {"dab", {0.268, 0.570, 0.776}}}, completion);
}

TEST(StainMatrix, NormalisesRowsToUnitLength) {
    const StainMatrix m({{"a", {2, 0, 0}}, {"b", {0, 3, 0}}, {"c", {0, 0, 4}}});
    expect_vec(m.rows()[0], {1, 0, 0});
    expect_vec(m.rows()[1], {0, 1, 0});
    expect_vec(m.rows()[2], {0, 0, 1});
    expect_vec(m.inverse_column(1), {0, 1, 0});
    EXPECT_EQ(m.given_count(), 3);

    const StainMatrix n({{"a", {3, 4, 0}}, {"b", {0, 0, 7}}, {"c", {0, 1, 0}}});
    expect_vec(n.rows()[0], {0.6, 0.8, 0});
}

TEST(StainMatrix, InverseTimesMatrixIsIdentity) {
    expect_inverse_is_inverse(h_dab(ThirdVector::SquaresComplement));
    expect_inverse_is_inverse(h_dab(ThirdVector::CrossProduct));
    expect_inverse_is_inverse(
        StainMatrix({{"h", {0.65, 0.70, 0.29}}, {"e", {0.07, 0.99, 0.11}}, {"d", {0.27, 0.57, 0.78}}}));
}

TEST(StainMatrix, SquaresComplementOnHandValues) {
    // 1 - 0.36 - 0 = 0.64 -> 0.8;  1 - 0.64 - 0.36 = 0 -> 0;  1 - 0 - 0.64 = 0.36 -> 0.6; already unit length.
    const StainMatrix m({{"a", {0.6, 0.8, 0}}, {"b", {0, 0.6, 0.8}}}, ThirdVector::SquaresComplement);
    expect_vec(m.rows()[2], {0.8, 0.0, 0.6});
    EXPECT_EQ(m.channel_names()[2], kResidualChannel);
    EXPECT_EQ(m.given_count(), 2);
}

TEST(StainMatrix, SquaresComplementClampsNegativeToZero) {
    // a = (1,0,0), b = (1,1,0)/sqrt2: R: 1 - 1 - 0.5 < 0 -> 0; G: 1 - 0.5 -> sqrt(0.5); B: 1 -> 1;
    // normalised by sqrt(1.5).
    const StainMatrix m({{"a", {1, 0, 0}}, {"b", {1, 1, 0}}}, ThirdVector::SquaresComplement);
    expect_vec(m.rows()[2], {0.0, std::sqrt(0.5 / 1.5), std::sqrt(1.0 / 1.5)});
}

TEST(StainMatrix, CrossProductCompletion) {
    // (0.6,0.8,0) x (0,0.6,0.8) = (0.64, -0.48, 0.36), length sqrt(0.7696).
    const StainMatrix m({{"a", {0.6, 0.8, 0}}, {"b", {0, 0.6, 0.8}}}, ThirdVector::CrossProduct);
    const double len = std::sqrt(0.7696);
    expect_vec(m.rows()[2], {0.64 / len, -0.48 / len, 0.36 / len});
}

// Reference values: numpy.linalg.inv of the unit-row H-DAB matrix, third row completed as stated.
TEST(StainMatrix, HDabInverseMatchesNumpy) {
    const StainMatrix squares = h_dab(ThirdVector::SquaresComplement);
    expect_vec(squares.rows()[2], {0.71102723, 0.42318152, 0.56156716}, 1e-8);
    expect_vec(squares.inverse_column(1), {-1.4160021821, 0.8345120294, 1.1640033205}, 1e-9);
    expect_vec(squares.inverse_column(0), {-0.0428433475, 2.0723332642, -1.5074071436}, 1e-9);
    // scikit-image's hdx_from_rgb construction (cross product); its DAB column with unit rows.
    const StainMatrix cross = h_dab(ThirdVector::CrossProduct);
    expect_vec(cross.rows()[2], {0.63621423, -0.7100268, 0.30181683}, 1e-8);
    expect_vec(cross.inverse_column(1), {-0.68938773, 0.02359692, 1.50870556}, 1e-8);
}

TEST(StainMatrix, SingularMatrixIsInvalidArgument) {
    EXPECT_EQ(code_of([] {
                  StainMatrix({{"a", {1, 0, 0}}, {"b", {0, 1, 0}}, {"c", {1, 1, 0}}});
              }),
              ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([] { StainMatrix({{"a", {1, 1, 0}}, {"b", {2, 2, 0}}}); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([] {
                  StainMatrix({{"a", {1, 1, 0}}, {"b", {2, 2, 0}}}, ThirdVector::CrossProduct);
              }),
              ErrorCode::InvalidArgument);
    EXPECT_NE(message_of([] {
                  StainMatrix({{"a", {1, 0, 0}}, {"b", {0, 1, 0}}, {"c", {1, 1, 0}}});
              }).find("singular"),
              std::string::npos);
}

TEST(StainMatrix, RejectsBadVectorsAndNames) {
    EXPECT_EQ(code_of([] { StainMatrix({{"a", {1, 0, 0}}}); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([] {
                  StainMatrix({{"a", {1, 0, 0}}, {"b", {0, 1, 0}}, {"c", {0, 0, 1}}, {"d", {1, 1, 1}}});
              }),
              ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([] { StainMatrix({{"a", {0, 0, 0}}, {"b", {0, 1, 0}}}); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([] { StainMatrix({{"a", {-0.1, 1, 0}}, {"b", {0, 1, 1}}}); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([] { StainMatrix({{"a", {NAN, 1, 0}}, {"b", {0, 1, 1}}}); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([] { StainMatrix({{"DAB", {1, 0, 0}}, {"dab", {0, 1, 0}}}); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([] { StainMatrix({{"", {1, 0, 0}}, {"b", {0, 1, 0}}}); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([] { StainMatrix({{"a:b", {1, 0, 0}}, {"b", {0, 1, 0}}}); }), ErrorCode::InvalidArgument);
    EXPECT_EQ(code_of([] { StainMatrix({{"Residual", {1, 0, 0}}, {"b", {0, 1, 0}}}); }), ErrorCode::InvalidArgument);
}

TEST(StainMatrix, ChannelLookupIgnoresCase) {
    const StainMatrix m = h_dab(ThirdVector::SquaresComplement);
    EXPECT_EQ(m.channel_index("DAB"), 1u);
    EXPECT_EQ(m.channel_index("Hematoxylin"), 0u);
    EXPECT_EQ(m.channel_index("residual"), 2u);
    EXPECT_EQ(code_of([&] { m.channel_index("eosin"); }), ErrorCode::NotFound);
    const std::string message = message_of([&] { m.channel_index("eosin"); });
    EXPECT_NE(message.find("eosin"), std::string::npos);
    EXPECT_NE(message.find("hematoxylin"), std::string::npos);
    EXPECT_NE(message.find("dab"), std::string::npos);
}

TEST(StainMatrix, DisplayColourIsTransmittedUnitOd) {
    // 255 * 10^-1 = 25.5 rounds to 26; zero OD transmits 255.
    const StainMatrix m({{"a", {1, 0, 0}}, {"b", {0, 1, 0}}, {"c", {0, 0, 1}}});
    EXPECT_EQ(m.display_colour(0), (Rgb8{26, 255, 255}));
    // H-DAB: 255 * 10^-row with unit rows (numpy: 137.53 68.58 42.67 and 57.08 50.41 131.99).
    const StainMatrix hd = h_dab(ThirdVector::SquaresComplement);
    EXPECT_EQ(hd.display_colour(1), (Rgb8{138, 69, 43}));
    EXPECT_EQ(hd.display_colour(0), (Rgb8{57, 50, 132}));
}

TEST(StainMatrix, ParsesTextForm) {
    const StainMatrix m = parse_stain_matrix(" Hema : 0.65,0.70, 0.29;dab:0.27,0.57,0.78 ");
    EXPECT_EQ(m.channel_names()[0], "Hema");
    EXPECT_EQ(m.channel_names()[1], "dab");
    EXPECT_EQ(m.channel_names()[2], kResidualChannel);
    const double len = std::sqrt(0.27 * 0.27 + 0.57 * 0.57 + 0.78 * 0.78);
    expect_vec(m.rows()[1], {0.27 / len, 0.57 / len, 0.78 / len});

    const StainMatrix three = parse_stain_matrix("a:1,0,0;b:0,1,0;c:0,0,1");
    EXPECT_EQ(three.given_count(), 3);
    EXPECT_EQ(three.channel_names()[2], "c");
}

TEST(StainMatrix, MalformedTextIsInvalidArgument) {
    for (const char* text :
         {"a:1,2", "a:1,2,3,4", "a:x,1,1;b:0,1,0", "a 1,2,3;b:1,0,0", "a:1,2,3;", "a:1,,3;b:0,1,0", "a:1,0,0"}) {
        EXPECT_EQ(code_of([&] { parse_stain_matrix(text); }), ErrorCode::InvalidArgument) << text;
    }
    EXPECT_NE(message_of([] { parse_stain_matrix("a:x,1,1;b:0,1,0"); }).find("'x'"), std::string::npos);
}

}  // namespace
}  // namespace scalestain
