#include "pipeline/stain_presets.hpp"

#include <array>
#include <vector>

#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

// Sources:
//  [RJ]  A. C. Ruifrok, D. A. Johnston, "Quantification of histochemical staining by color deconvolution",
//        Anal. Quant. Cytol. Histol. 23(4):291-299, 2001, Table 1 (normalised OD: hematoxylin 0.65 0.70 0.29,
//        eosin 0.07 0.99 0.11, DAB 0.27 0.57 0.78).
//  [GL]  ImageJ/Fiji Colour Deconvolution plugin, G. Landini (Colour_Deconvolution.java built-in vectors;
//        three-decimal versions of [RJ] plus vectors measured in Landini's lab, marked "GL" there).
//  [SK]  scikit-image, skimage/color/colorconv.py (rgb_from_hed, rgb_from_hdx, ... taken from [GL]).

// H DAB in [GL] and rgb_from_hdx in [SK]; [RJ] Table 1 to two decimals.
constexpr std::array kHDab{PresetStain{"hematoxylin", {0.650, 0.704, 0.286}},
                           PresetStain{"dab", {0.268, 0.570, 0.776}}};
// Hematoxylin and eosin of [RJ] Table 1 as given to three decimals by [GL] ("H&E DAB"). [GL]'s own
// "H&E" uses lab-measured vectors (0.644211 0.716556 0.266844 / 0.092789 0.954111 0.283111); the [RJ]
// ones are kept so that H-E and H-E-DAB agree on hematoxylin and eosin.
constexpr std::array kHE{PresetStain{"hematoxylin", {0.650, 0.704, 0.286}},
                         PresetStain{"eosin", {0.072, 0.990, 0.105}}};
// "H&E DAB" in [GL]; rgb_from_hed in [SK] uses the two-decimal [RJ] values.
constexpr std::array kHEDab{PresetStain{"hematoxylin", {0.650, 0.704, 0.286}},
                            PresetStain{"eosin", {0.072, 0.990, 0.105}}, PresetStain{"dab", {0.268, 0.570, 0.776}}};
// "H AEC" in [GL]; rgb_from_hax in [SK].
constexpr std::array kHAec{PresetStain{"hematoxylin", {0.650, 0.704, 0.286}},
                           PresetStain{"aec", {0.2743, 0.6796, 0.6803}}};
// "FastRed FastBlue DAB" in [GL]; rgb_from_rbd in [SK].
constexpr std::array kFastRedFastBlueDab{PresetStain{"fast-red", {0.21393921, 0.85112669, 0.47794022}},
                                         PresetStain{"fast-blue", {0.74890292, 0.60624161, 0.26731082}},
                                         PresetStain{"dab", {0.268, 0.570, 0.776}}};
// "Methyl Green DAB" in [GL] (methyl green "as in Ruifrok & Johnston"); rgb_from_gdx in [SK].
constexpr std::array kMethylGreenDab{PresetStain{"methyl-green", {0.98003, 0.144316, 0.133146}},
                                     PresetStain{"dab", {0.268, 0.570, 0.776}}};
// "Giemsa" in [GL] (GL methyl blue and GL eosin); rgb_from_bex in [SK].
constexpr std::array kGiemsa{PresetStain{"methyl-blue", {0.834750233, 0.513556283, 0.196330403}},
                             PresetStain{"eosin", {0.092789, 0.954111, 0.283111}}};
// Ziehl-Neelsen (carbol fuchsin, methylene blue counterstain): neither [GL], [SK] nor QuPath publish
// vectors, so these are derived from published absorbance spectra: basic fuchsin (pararosaniline /
// rosaniline) peak at ~545 nm, ~75 nm wide, weak blue shoulder; methylene blue monomer peak at 664 nm with
// the dimer shoulder at ~612 nm (~0.45 of the peak), almost no absorbance below 500 nm. Each spectrum was
// modelled as Gaussians, attenuated through typical camera bands (R 610 nm, G 540 nm, B 460 nm, ~30 nm
// wide) at peak absorbance 0.3-0.6, and the resulting OD normalised (stable to 0.01 over that range).
// Cross-checks: carbol fuchsin lies near [GL]'s PAS vector (Schiff reagent is made from basic fuchsin),
// methylene blue near [RJ]'s methyl green. Measure your own vectors on your slides for accurate work.
constexpr std::array kZiehlNeelsen{PresetStain{"carbol-fuchsin", {0.30, 0.92, 0.23}},
                                   PresetStain{"methylene-blue", {0.99, 0.14, 0.06}}};
// "Feulgen Light Green" in [GL]; rgb_from_fgx in [SK].
constexpr std::array kFeulgenLightGreen{PresetStain{"feulgen", {0.46420921, 0.83008335, 0.30827187}},
                                        PresetStain{"light-green", {0.94705542, 0.25373821, 0.19650764}}};
// "Masson Trichrome" in [GL] (GL methyl blue, GL ponceau fuchsin); rgb_from_bpx in [SK].
constexpr std::array kMassonTrichrome{PresetStain{"methyl-blue", {0.7995107, 0.5913521, 0.10528667}},
                                      PresetStain{"ponceau-fuchsin", {0.09997159, 0.73738605, 0.6680326}}};
// "Azan-Mallory" in [GL] (aniline blue, azocarmine, orange G); rgb_from_bro in [SK].
constexpr std::array kAzanMallory{PresetStain{"aniline-blue", {0.853033, 0.508733, 0.112656}},
                                  PresetStain{"azocarmine", {0.09289875, 0.8662008, 0.49098468}},
                                  PresetStain{"orange-g", {0.10732849, 0.36765403, 0.9237484}}};
// "Alcian blue & H" in [GL]; rgb_from_ahx in [SK].
constexpr std::array kAlcianBlueH{PresetStain{"alcian-blue", {0.874622, 0.457711, 0.158256}},
                                  PresetStain{"hematoxylin", {0.552556, 0.7544, 0.353744}}};
// "H PAS" in [GL]; rgb_from_hpx in [SK].
constexpr std::array kHPas{PresetStain{"hematoxylin", {0.644211, 0.716556, 0.266844}},
                           PresetStain{"pas", {0.175411, 0.972178, 0.154589}}};

constexpr std::array kPresets{
    StainPreset{"H-DAB", "hematoxylin and DAB (immunohistochemistry)", kHDab},
    StainPreset{"H-E", "hematoxylin and eosin", kHE},
    StainPreset{"H-E-DAB", "hematoxylin, eosin and DAB", kHEDab},
    StainPreset{"H-AEC", "hematoxylin and AEC", kHAec},
    StainPreset{"FastRed-FastBlue-DAB", "fast red, fast blue and DAB", kFastRedFastBlueDab},
    StainPreset{"Methyl-Green-DAB", "methyl green and DAB", kMethylGreenDab},
    StainPreset{"Giemsa", "Giemsa: methyl blue and eosin", kGiemsa},
    StainPreset{"Ziehl-Neelsen", "Ziehl-Neelsen: carbol fuchsin, methylene blue counterstain", kZiehlNeelsen},
    StainPreset{"Feulgen-Light-Green", "Feulgen and light green", kFeulgenLightGreen},
    StainPreset{"Masson-Trichrome", "Masson trichrome: methyl blue and ponceau fuchsin", kMassonTrichrome},
    StainPreset{"Azan-Mallory", "Azan-Mallory: aniline blue, azocarmine and orange G", kAzanMallory},
    StainPreset{"Alcian-Blue-H", "alcian blue and hematoxylin", kAlcianBlueH},
    StainPreset{"H-PAS", "hematoxylin and periodic acid-Schiff", kHPas},
};

}  // namespace

std::span<const StainPreset> stain_presets() noexcept { return kPresets; }

const StainPreset& find_stain_preset(std::string_view name) {
    for (const StainPreset& preset : kPresets) {
        if (stain_name_equals(preset.name, name)) return preset;
    }
    throw Error(ErrorCode::NotFound,
                "unknown stain preset '" + std::string(name) + "'; known presets: " + stain_preset_names());
}

StainMatrix preset_stain_matrix(std::string_view name, ThirdVector completion) {
    const StainPreset& preset = find_stain_preset(name);
    std::vector<StainVector> stains;
    for (const PresetStain& s : preset.stains) stains.push_back({std::string(s.name), s.od});
    return StainMatrix(std::move(stains), completion);
}

StainMatrix stain_matrix_from_spec(std::string_view spec, ThirdVector completion) {
    if (spec.find(':') != std::string_view::npos) return parse_stain_matrix(spec, completion);
    return preset_stain_matrix(spec, completion);
}

std::string stain_preset_names() {
    std::string names;
    for (const StainPreset& preset : kPresets) {
        if (!names.empty()) names += ", ";
        names += preset.name;
    }
    return names;
}

std::string stain_display_name(std::string_view channel) {
    for (std::string_view acronym : {"dab", "aec", "pas"}) {
        if (!stain_name_equals(channel, acronym)) continue;
        std::string upper(channel);
        for (char& c : upper) c = char(c >= 'a' && c <= 'z' ? c - 'a' + 'A' : c);
        return upper;
    }
    std::string name(channel);
    for (char& c : name)
        if (c == '-') c = ' ';
    return name;
}

}  // namespace scalestain
