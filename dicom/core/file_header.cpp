#include "dicom/core/file_header.hpp"

#include <cstdio>
#include <cstring>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcmetinf.h>
#include <dcmtk/dcmdata/dcuid.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "dicom/core/dcmtk_util.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

// Values larger than this are left in the file: only the attributes before Pixel Data are read anyway.
constexpr Uint32 kMaxReadLength = 4096;

// A cheap look at the first bytes before DCMTK parses: a Part 10 file has "DICM" at offset 128, and a
// file without the preamble (an old raw dataset) starts with a group 0002 or 0008 attribute. Anything else
// (a TIFF or the ground truth JSON beside a slide) is refused here; DCMTK would read such a file through
// looking for a dataset, which costs a whole read of a large image. A file that cannot be opened is left
// to DCMTK, whose error names the reason.
bool may_be_dicom(const std::string& path) {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return true;
    unsigned char head[132] = {};
    const std::size_t n = std::fread(head, 1, sizeof head, f);
    std::fclose(f);
    if (n == sizeof head && std::memcmp(head + 128, "DICM", 4) == 0) return true;
    if (n < 8) return false;
    const unsigned little = unsigned(head[0]) | unsigned(head[1]) << 8;
    const unsigned big = unsigned(head[0]) << 8 | unsigned(head[1]);
    return little == 0x0002 || little == 0x0008 || big == 0x0002 || big == 0x0008;
}

}  // namespace

FileHeader read_file_header(const std::string& path) {
    dcmtk::init_once();
    if (!may_be_dicom(path))
        throw Error(ErrorCode::CorruptData,
                    path + ": not a DICOM file (no DICM prefix, and it does not start with a DICOM attribute)");
    FileHeader h;
    h.file = std::make_unique<DcmFileFormat>();
    const OFCondition loaded = h.file->loadFileUntilTag(path.c_str(), EXS_Unknown, EGL_noChange, kMaxReadLength,
                                                        ERM_autoDetect, DCM_PixelData);
    DcmDataset& ds = *h.file->getDataset();
    DcmMetaInfo& meta = *h.file->getMetaInfo();
    h.sop_class_uid = dcmtk::get_uid(ds, DCM_SOPClassUID);
    if (h.sop_class_uid.empty()) h.sop_class_uid = dcmtk::get_string(meta, DCM_MediaStorageSOPClassUID);
    if (loaded.bad() || h.sop_class_uid.empty()) {
        throw Error(ErrorCode::CorruptData,
                    path + ": not a DICOM file (" +
                        (loaded.bad() ? std::string(loaded.text()) : std::string("no SOP Class UID")) + ")");
    }
    h.sop_instance_uid = dcmtk::get_uid(ds, DCM_SOPInstanceUID);
    if (h.sop_instance_uid.empty()) h.sop_instance_uid = dcmtk::get_string(meta, DCM_MediaStorageSOPInstanceUID);
    h.transfer_syntax_uid = dcmtk::get_string(meta, DCM_TransferSyntaxUID);
    if (h.transfer_syntax_uid.empty()) {
        h.transfer_syntax_uid = DcmXfer(ds.getOriginalXfer()).getXferID();
        h.transfer_syntax_detected = true;
    }
    return h;
}

std::string uid_with_name(const std::string& uid) {
    const char* name = dcmFindNameOfUID(uid.c_str());
    return name ? std::string(name) + " (" + uid + ")" : uid;
}

void require_sop_class(const std::string& path, const std::string& actual, std::string_view required) {
    if (actual == required) return;
    throw Error(ErrorCode::Unsupported,
                path + ": SOP class " + uid_with_name(actual) + " is not " + uid_with_name(std::string(required)));
}

}  // namespace scalestain
