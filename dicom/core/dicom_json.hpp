// DICOM JSON (PS3.18 F.2) of plain attribute values and of a stored file's header, and the data
// dictionary's keywords and VRs, for the daemon's DICOMweb answers. No DCMTK types in the interface: the
// DICOM JSON model is an nlohmann::ordered_json (attributes in tag order), spelled as text by the service.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace scalestain {

// One attribute in DICOM string form: multiple values joined by '\\', numbers as their decimal text.
struct JsonAttribute {
    std::uint16_t group = 0, element = 0;
    std::string vr;  // two letters
    std::string value;
};

// A tag of the data dictionary with its VR.
struct DictionaryTag {
    std::uint16_t group = 0, element = 0;
    std::string vr;
};

// The tag of a dictionary keyword ("PatientName") or of eight hex digits ("00100010"); nullopt when the
// keyword is unknown or the text no tag. The VR is the dictionary's ("UN" for an unknown hex tag; the
// first of several, e.g. "US" for "US or SS"). Thread-safe.
std::optional<DictionaryTag> dictionary_tag(std::string_view keyword_or_hex);

// The DICOM JSON object {"GGGGEEEE": {"vr": ..., "Value": [...]}, ...} of `attributes`, in tag order
// (PN values as {"Alphabetic": ...}, IS/DS/binary numbers as JSON numbers, empty values without "Value").
// Throws Error(InvalidArgument) for a value its VR cannot hold. Strings are kept as their bytes, UTF-8 or not
// (the text spelling decides what becomes of other bytes). Thread-safe.
nlohmann::ordered_json dicom_json_object(const std::vector<JsonAttribute>& attributes);

// The DICOM JSON object of the data set of the DICOM file at `path`: every attribute, sequences included,
// without the file meta information. Pixel Data (and Float / Double Float Pixel Data) is not read: it is
// given as {"vr": "OB", "OW", "OF" or "OD", "BulkDataURI": pixel_data_uri}, after the other attributes.
// Other binary values are InlineBinary (base64 of their little endian bytes). Values are read from the file only as far
// as the header goes, so a slide of gigabytes costs the size of its header. Throws Error(Io) when the file
// cannot be read, Error(CorruptData) when it is no DICOM file. Thread-safe.
nlohmann::ordered_json dicom_json_of_file(const std::string& path, const std::string& pixel_data_uri);

}  // namespace scalestain
