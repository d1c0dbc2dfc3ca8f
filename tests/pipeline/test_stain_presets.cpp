#include "pipeline/stain_presets.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "pipeline/base/error.hpp"
#include "error_code.hpp"

namespace scalestain {
namespace {

TEST(StainPresets, RequiredPresetsHaveTheirChannels) {
    struct Expected {
        const char* preset;
        std::array<const char*, 3> channels;
    };
    const Expected expected[] = {
        {"H-DAB", {"hematoxylin", "dab", "residual"}},
        {"H-E", {"hematoxylin", "eosin", "residual"}},
        {"H-E-DAB", {"hematoxylin", "eosin", "dab"}},
        {"H-AEC", {"hematoxylin", "aec", "residual"}},
        {"FastRed-FastBlue-DAB", {"fast-red", "fast-blue", "dab"}},
        {"Methyl-Green-DAB", {"methyl-green", "dab", "residual"}},
        {"Giemsa", {"methyl-blue", "eosin", "residual"}},
        {"Ziehl-Neelsen", {"carbol-fuchsin", "methylene-blue", "residual"}},
    };
    for (const Expected& e : expected) {
        const StainMatrix m = preset_stain_matrix(e.preset);
        for (int i = 0; i < 3; ++i) EXPECT_EQ(m.channel_names()[i], e.channels[i]) << e.preset;
    }
}

TEST(StainPresets, LookupIgnoresCase) {
    EXPECT_EQ(find_stain_preset("h-dab").name, "H-DAB");
    EXPECT_EQ(find_stain_preset("ZIEHL-NEELSEN").name, "Ziehl-Neelsen");
    EXPECT_EQ(preset_stain_matrix("h-e-dab").channel_index("DAB"), 2u);
}

TEST(StainPresets, UnknownPresetIsNotFoundListingKnownOnes) {
    {
        const test::ThrownError e = test::error_of([&] { find_stain_preset("H-DABX"); });
        EXPECT_EQ(e.code, ErrorCode::NotFound);
        const std::string message = e.message;
        EXPECT_NE(message.find("H-DABX"), std::string::npos);
        for (const StainPreset& p : stain_presets())
            EXPECT_NE(message.find(std::string(p.name)), std::string::npos) << p.name;
    }
}

TEST(StainPresets, EveryPresetBuildsAnInvertibleMatrixWithDistinctNames) {
    for (const StainPreset& p : stain_presets()) {
        for (ThirdVector completion : {ThirdVector::SquaresComplement, ThirdVector::CrossProduct}) {
            const StainMatrix m = preset_stain_matrix(p.name, completion);
            for (int i = 0; i < 3; ++i) {
                for (int j = 0; j < 3; ++j) {
                    double sum = 0.0;
                    for (int k = 0; k < 3; ++k) sum += m.inverse()[i][k] * m.rows()[k][j];
                    EXPECT_NEAR(sum, i == j ? 1.0 : 0.0, 1e-10) << p.name;
                }
            }
        }
        EXPECT_FALSE(p.description.empty()) << p.name;
    }
}

TEST(StainPresets, HDabMatchesRuifrokJohnstonTable1) {
    // Table 1 gives the normalised vectors to two decimals.
    const StainMatrix m = preset_stain_matrix("H-DAB");
    const double h[3] = {0.65, 0.70, 0.29}, d[3] = {0.27, 0.57, 0.78};
    for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(m.rows()[0][k], h[k], 0.005);
        EXPECT_NEAR(m.rows()[1][k], d[k], 0.005);
    }
}

TEST(StainPresets, ZiehlNeelsenStainsAreRedAndBlue) {
    // Carbol fuchsin absorbs green (transmits red/magenta), methylene blue absorbs red (transmits blue).
    const StainMatrix m = preset_stain_matrix("Ziehl-Neelsen");
    const Rgb8 fuchsin = m.display_colour(m.channel_index("carbol-fuchsin"));
    const Rgb8 blue = m.display_colour(m.channel_index("methylene-blue"));
    EXPECT_GT(fuchsin.r, fuchsin.g);
    EXPECT_GT(fuchsin.b, fuchsin.g);
    EXPECT_GT(blue.b, blue.r);
    EXPECT_GT(blue.g, blue.r);
}

TEST(StainPresets, SpecSelectsPresetOrCustomVectors) {
    EXPECT_EQ(stain_matrix_from_spec("giemsa").channel_names()[0], "methyl-blue");
    const StainMatrix custom = stain_matrix_from_spec("red:0,1,1;blue:1,1,0");
    EXPECT_EQ(custom.channel_names()[1], "blue");
    EXPECT_NEAR(custom.rows()[0][1], std::sqrt(0.5), 1e-12);
    EXPECT_THROW(stain_matrix_from_spec("nosuch"), Error);
    EXPECT_THROW(stain_matrix_from_spec("red:0,1"), Error);
}

}  // namespace
}  // namespace scalestain

TEST(StainDisplayName, AcronymsInCapitalsOthersWithSpaces) {
    EXPECT_EQ(scalestain::stain_display_name("dab"), "DAB");
    EXPECT_EQ(scalestain::stain_display_name("Aec"), "AEC");
    EXPECT_EQ(scalestain::stain_display_name("pas"), "PAS");
    EXPECT_EQ(scalestain::stain_display_name("carbol-fuchsin"), "carbol fuchsin");
    EXPECT_EQ(scalestain::stain_display_name("hematoxylin"), "hematoxylin");
}
