// Named stain matrices with published OD vectors (sources cited per preset in stain_presets.cpp).
// Preset names: H-DAB, H-E, H-E-DAB, H-AEC, FastRed-FastBlue-DAB, Methyl-Green-DAB, Giemsa, Ziehl-Neelsen,
// Feulgen-Light-Green, Masson-Trichrome, Azan-Mallory, Alcian-Blue-H, H-PAS. All functions here are
// thread-safe (the table is constant).
#pragma once

#include <span>
#include <string>
#include <string_view>

#include "pipeline/stain_matrix.hpp"

namespace scalestain {

struct PresetStain {
    std::string_view name;
    Vec3 od;
};

struct StainPreset {
    std::string_view name;
    std::string_view description;
    std::span<const PresetStain> stains;  // 2 or 3; a third is completed by StainMatrix
};

// Every preset, in a fixed order.
std::span<const StainPreset> stain_presets() noexcept;

// The preset named `name` (case-insensitive). Throws Error(NotFound) listing the known preset names.
const StainPreset& find_stain_preset(std::string_view name);

// The preset's matrix (third vector, if missing, completed by `completion`). Throws as find_stain_preset.
StainMatrix preset_stain_matrix(std::string_view name, ThirdVector completion = kDefaultThirdVector);

// A command-line stain argument: custom vectors when `spec` contains ':' ("name:r,g,b;name:r,g,b", see
// parse_stain_matrix), else a preset name. Throws as parse_stain_matrix or find_stain_preset.
StainMatrix stain_matrix_from_spec(std::string_view spec, ThirdVector completion = kDefaultThirdVector);

// How a channel is named to people (series descriptions, legends): stains known by their acronym in
// capitals ("dab" -> "DAB", "aec" -> "AEC", "pas" -> "PAS"), others with spaces for hyphens
// ("carbol-fuchsin" -> "carbol fuchsin"). Thread-safe.
std::string stain_display_name(std::string_view channel);

// "H-DAB, H-E, ..." for help texts and error messages.
std::string stain_preset_names();

}  // namespace scalestain
