// The DICOM JSON model (PS3.18 F.2) of plain attributes: tag order, PN groups, IS/DS and binary numbers as
// numbers, empty values, AT tags, and a value its VR cannot hold; of whole files: the same model as DCMTK's
// own DICOM JSON writer gives (the independent reference), Pixel Data as a bulk data reference.
#include <gtest/gtest.h>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdatset.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcjson.h>

#include <sstream>
#include <string>
#include <vector>

#include "dicom/core/dicom_json.hpp"
#include "pipeline/base/error.hpp"

using namespace scalestain;

namespace {

TEST(DicomJson, AttributesInTagOrderWithTheirValuesAsTheModelTypesThem) {
    const nlohmann::ordered_json o = dicom_json_object({{0x0020, 0x000D, "UI", "1.2.3"},
                                                        {0x0008, 0x0020, "DA", "20240501"},
                                                        {0x0010, 0x0010, "PN", "Doe^Jane"},
                                                        {0x0020, 0x0011, "IS", "-4"},
                                                        {0x0018, 0x0050, "DS", "1.5e-3"},
                                                        {0x0028, 0x0002, "US", "3"},
                                                        {0x0020, 0x9165, "AT", "(0010,0020)"},
                                                        {0x0008, 0x0061, "CS", "SM\\\\OT"},
                                                        {0x0010, 0x0020, "LO", ""}});
    std::vector<std::string> keys;
    for (const auto& [key, value] : o.items()) keys.push_back(key);
    EXPECT_EQ(keys, (std::vector<std::string>{"00080020", "00080061", "00100010", "00100020", "00180050", "0020000D",
                                              "00200011", "00209165", "00280002"}));
    EXPECT_EQ(o["00080020"], (nlohmann::ordered_json{{"vr", "DA"}, {"Value", {"20240501"}}}));
    EXPECT_EQ(o["00100010"]["Value"][0], (nlohmann::ordered_json{{"Alphabetic", "Doe^Jane"}}));
    EXPECT_EQ(o["00200011"]["Value"][0], -4);
    EXPECT_DOUBLE_EQ(o["00180050"]["Value"][0].get<double>(), 1.5e-3);
    EXPECT_EQ(o["00280002"]["Value"][0], 3);
    EXPECT_EQ(o["00209165"]["Value"][0], "00100020");
    // An empty value among others is null; an attribute without a value has no "Value".
    EXPECT_EQ(o["00080061"]["Value"], (nlohmann::ordered_json{"SM", nullptr, "OT"}));
    EXPECT_EQ(o["00100020"], (nlohmann::ordered_json{{"vr", "LO"}}));
}

TEST(DicomJson, AValueItsVrCannotHoldIsRefused) {
    EXPECT_THROW((void)dicom_json_object({{0x0028, 0x0010, "US", "many"}}), Error);
}

// DCMTK's DICOM JSON of the file's data set without its Pixel Data.
nlohmann::ordered_json dcmtk_json_without_pixels(const std::string& path) {
    DcmFileFormat file;
    EXPECT_TRUE(file.loadFile(path.c_str()).good()) << path;
    DcmDataset& ds = *file.getDataset();
    delete ds.remove(DCM_PixelData);
    DcmJsonFormatCompact format(OFFalse);
    std::ostringstream out;
    EXPECT_TRUE(ds.writeJsonExt(out, format, OFFalse, OFFalse).good()) << path;
    return nlohmann::ordered_json::parse("{" + out.str() + "}");
}

TEST(DicomJson, AFilesHeaderIsTheModelDcmtksWriterGives) {
    for (const char* name : {"hd_sm_image_jpegls.dcm", "w2d_jpeg.dicom", "gmi_camelyon_jpeg.dcm",
                             "hd_sm_annotations.dcm", "hd_seg_image_sm_dots_tiled_full.dcm"}) {
        const std::string path = std::string(SCALESTAIN_TEST_DATA) + "/dicom/" + name;
        nlohmann::ordered_json ours = dicom_json_of_file(path, "http://x/bulk");
        if (ours.contains("7FE00010")) {
            EXPECT_EQ(ours["7FE00010"]["BulkDataURI"], "http://x/bulk") << name;
            EXPECT_EQ(ours.back(), ours["7FE00010"]) << name << ": Pixel Data comes last";
            ours.erase("7FE00010");
        }
        const nlohmann::ordered_json reference = dcmtk_json_without_pixels(path);
        // The differences, as a JSON patch from DCMTK's to ours: [] when they agree.
        EXPECT_EQ(ours, reference) << name << ": "
                                   << nlohmann::json::diff(nlohmann::json(reference), nlohmann::json(ours)).dump();
    }
}

}  // namespace
