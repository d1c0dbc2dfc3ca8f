#include "dicom/read/instance_validator.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <new>
#include <set>
#include <string_view>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcmetinf.h>
#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcpixseq.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/core/transfer_syntax.hpp"
#include "dicom/core/uid_syntax.hpp"
#include "dicom/core/wsi_level.hpp"

namespace scalestain {
namespace {

using dcmtk::get_int;
using dcmtk::get_item;
using dcmtk::get_string;
using dcmtk::get_uid;

// Values larger than this stay in the file: the check never reads pixel values.
constexpr Uint32 kMaxReadLength = 256;

InstanceProblem problem(InstanceFault fault, std::string attribute, std::string detail) {
    return InstanceProblem{fault, std::move(attribute), std::move(detail)};
}

// The UIDs that name the instance, its series and study in the store (folders, index keys). Others, such
// as the Frame of Reference UID, are carried but never keys: a converter's over-long one is tolerated.
std::optional<InstanceProblem> check_uids(DcmDataset& ds) {
    const std::pair<const char*, DcmTagKey> required[] = {
        {"SOP Class UID (0008,0016)", DCM_SOPClassUID},
        {"SOP Instance UID (0008,0018)", DCM_SOPInstanceUID},
        {"Study Instance UID (0020,000D)", DCM_StudyInstanceUID},
        {"Series Instance UID (0020,000E)", DCM_SeriesInstanceUID},
    };
    for (const auto& [name, tag] : required) {
        const std::string uid = get_uid(ds, tag);
        if (const std::string why = uid_syntax_problem(uid); !why.empty())
            return problem(InstanceFault::IodViolation, name, "not a valid UID: " + why);
    }
    return std::nullopt;
}

std::optional<InstanceProblem> check_pixel_format(DcmDataset& ds) {
    const auto samples = get_int(ds, DCM_SamplesPerPixel);
    if (!samples || (*samples != 1 && *samples != 3))
        return problem(InstanceFault::IodViolation, "Samples per Pixel (0028,0002)",
                       samples ? std::to_string(*samples) + " is neither 1 nor 3" : "absent");
    const auto bits = get_int(ds, DCM_BitsAllocated);
    if (!bits || *bits < 1 || (*bits != 1 && *bits % 8 != 0))
        return problem(InstanceFault::IodViolation, "Bits Allocated (0028,0100)",
                       bits ? std::to_string(*bits) + " is not 1 or a multiple of 8" : "absent");
    if (*bits != 8)
        return problem(InstanceFault::Unsupported, "Bits Allocated (0028,0100)",
                       std::to_string(*bits) + ": only 8 is read");
    const std::string photometric = get_string(ds, DCM_PhotometricInterpretation);
    if (photometric == "PALETTE COLOR")
        return problem(InstanceFault::Unsupported, "Photometric Interpretation (0028,0004)",
                       "PALETTE COLOR is not read");
    // PS3.3 C.8.12.4.1.5 (VL Whole Slide Microscopy Image): these, with their number of samples.
    static const std::set<std::string_view> kColour = {"RGB", "YBR_FULL", "YBR_FULL_422", "YBR_ICT", "YBR_RCT"};
    const bool monochrome = photometric == "MONOCHROME2";
    if (!monochrome && !kColour.count(photometric))
        return problem(InstanceFault::IodViolation, "Photometric Interpretation (0028,0004)",
                       photometric.empty() ? std::string("absent") : "'" + photometric + "' is not allowed");
    if (monochrome != (*samples == 1))
        return problem(InstanceFault::IodViolation, "Samples per Pixel (0028,0002)",
                       std::to_string(*samples) + " with " + photometric);
    return std::nullopt;
}

// Number of Frames, nullopt-free: 1 when absent (a single-frame image).
std::optional<InstanceProblem> read_frames(DcmDataset& ds, long& frames) {
    frames = 1;
    if (!ds.tagExists(DCM_NumberOfFrames)) return std::nullopt;
    const auto value = get_int(ds, DCM_NumberOfFrames);
    if (!value || *value < 1)
        return problem(InstanceFault::IodViolation, "Number of Frames (0028,0008)",
                       value ? std::to_string(*value) + " is below 1" : "not a number");
    frames = *value;
    return std::nullopt;
}

bool frame_has_position(DcmItem* groups) {
    DcmItem* position = groups ? get_item(*groups, DCM_PlanePositionSlideSequence) : nullptr;
    return position && get_int(*position, DCM_ColumnPositionInTotalImagePixelMatrix) &&
           get_int(*position, DCM_RowPositionInTotalImagePixelMatrix);
}

// TILED_FULL: the frames fill the matrix (or, in a concatenation, fit in it); TILED_SPARSE: each frame
// has its position.
std::optional<InstanceProblem> check_tiling(DcmDataset& ds, long frames, long rows, long columns, long total_rows,
                                            long total_columns) {
    const std::string organization = get_string(ds, DCM_DimensionOrganizationType);
    const long items = long(dcmtk::count_items(ds, DCM_PerFrameFunctionalGroupsSequence));
    const bool sparse =
        organization == "TILED_SPARSE" || (organization != "TILED_FULL" && items >= frames &&
                                           frame_has_position(get_item(ds, DCM_PerFrameFunctionalGroupsSequence)));
    if (sparse) {
        if (items != frames)
            return problem(InstanceFault::IodViolation, "Per-Frame Functional Groups Sequence (5200,9230)",
                           std::to_string(items) + " items for " + std::to_string(frames) + " frames (TILED_SPARSE)");
        DcmSequenceOfItems* per_frame = nullptr;
        ds.findAndGetSequence(DCM_PerFrameFunctionalGroupsSequence, per_frame);
        DcmObject* item = nullptr;
        for (long f = 1; f <= frames; ++f) {
            item = per_frame ? per_frame->nextInContainer(item) : nullptr;  // item after item: linear
            if (!frame_has_position(dynamic_cast<DcmItem*>(item)))
                return problem(InstanceFault::IodViolation, "Plane Position (Slide) Sequence (0048,021A)",
                               "no position for frame " + std::to_string(f) + " (TILED_SPARSE)");
        }
        return std::nullopt;
    }
    const long across = (total_columns + columns - 1) / columns;
    const long down = (total_rows + rows - 1) / rows;
    const long planes = std::max<long>(1, get_int(ds, DCM_TotalPixelMatrixFocalPlanes).value_or(1));
    const long paths = std::max<long>(
        1, get_int(ds, DCM_NumberOfOpticalPaths).value_or(long(dcmtk::count_items(ds, DCM_OpticalPathSequence))));
    const long capacity = across * down * planes * paths;  // < 2^38 * planes * paths: the sides are bounded
    const bool concatenated = ds.tagExists(DCM_ConcatenationUID) || ds.tagExists(DCM_ConcatenationFrameOffsetNumber);
    const long offset = get_int(ds, DCM_ConcatenationFrameOffsetNumber).value_or(0);
    if (concatenated ? (offset < 0 || offset + frames > capacity) : frames != capacity) {
        std::string detail = std::to_string(frames);
        if (concatenated) detail += " from offset " + std::to_string(offset);
        detail += ", but TILED_FULL " + std::to_string(across) + " x " + std::to_string(down) + " tiles";
        if (planes * paths > 1) detail += " x " + std::to_string(planes * paths) + " planes/paths";
        detail += " hold " + std::to_string(capacity);
        return problem(InstanceFault::IodViolation, "Number of Frames (0028,0008)", detail);
    }
    return std::nullopt;
}

// Pixel Data present, encapsulated exactly when the transfer syntax is, and holding every frame.
std::optional<InstanceProblem> check_pixel_data(DcmDataset& ds, const std::string& transfer_syntax, long frames,
                                                long rows, long columns) {
    static const std::string kAttribute = "Pixel Data (7FE0,0010)";
    DcmElement* element = nullptr;
    if (ds.findAndGetElement(DCM_PixelData, element).bad() || element == nullptr)
        return problem(InstanceFault::IodViolation, kAttribute, "absent");
    const bool encapsulated = element->getLengthField() == DCM_UndefinedLength;
    const bool native_syntax = transfer_syntax_kind(transfer_syntax) == PixelEncoding::Native;
    if (encapsulated == native_syntax)
        return problem(
            InstanceFault::CannotUnderstand, kAttribute,
            std::string(encapsulated ? "encapsulated" : "native") + " on transfer syntax " + transfer_syntax);
    if (encapsulated) {
        DcmPixelSequence* fragments = nullptr;
        auto* pixel_data = static_cast<DcmPixelData*>(element);
        if (pixel_data->getEncapsulatedRepresentation(ds.getOriginalXfer(), nullptr, fragments).bad() || !fragments)
            return problem(InstanceFault::CannotUnderstand, kAttribute, "no fragments can be read");
        const long items = long(fragments->card());  // the Basic Offset Table item, then the fragments
        if (items - 1 < frames)
            return problem(
                InstanceFault::CannotUnderstand, kAttribute,
                std::to_string(items > 0 ? items - 1 : 0) + " fragments for " + std::to_string(frames) + " frames");
        return std::nullopt;
    }
    const long samples = get_int(ds, DCM_SamplesPerPixel).value_or(1);
    const unsigned long long expected = (unsigned long long)rows * (unsigned long long)columns *
                                        (unsigned long long)samples * (unsigned long long)frames;
    const unsigned long long length = element->getLengthField();
    if (length != expected + (expected & 1))  // a native value is padded to even length
        return problem(
            InstanceFault::CannotUnderstand, kAttribute,
            std::to_string(length) + " bytes, " + std::to_string(frames) + " frames need " + std::to_string(expected));
    return std::nullopt;
}

std::optional<InstanceProblem> validate(DcmFileFormat& file) {
    DcmDataset& ds = *file.getDataset();
    if (auto p = check_uids(ds)) return p;
    const std::string sop_class = get_uid(ds, DCM_SOPClassUID);
    if (sop_class != kVlWholeSlideMicroscopySopClass)
        return problem(InstanceFault::Unsupported, "SOP Class UID (0008,0016)", sop_class + " is not VL WSI");
    std::string transfer_syntax = get_string(*file.getMetaInfo(), DCM_TransferSyntaxUID);
    if (transfer_syntax.empty()) transfer_syntax = DcmXfer(ds.getOriginalXfer()).getXferID();
    if (transfer_syntax_kind(transfer_syntax) == PixelEncoding::Unsupported)
        return problem(InstanceFault::Unsupported, "Transfer Syntax UID (0002,0010)", transfer_syntax + " is not read");
    // `scalestain convert` reads HTJ2K, but intake takes what peers send, and Debian 12's OpenJPH 0.9 ends the
    // process on some damaged HTJ2K codestreams instead of reporting them (docs/conformance-statement.md 8.3).
    if (transfer_syntax_kind(transfer_syntax) == PixelEncoding::Htj2k)
        return problem(InstanceFault::Unsupported, "Transfer Syntax UID (0002,0010)",
                       transfer_syntax + " (HTJ2K) is not taken in: its decoder is not safe on untrusted input");

    const auto rows = get_int(ds, DCM_Rows);
    const auto columns = get_int(ds, DCM_Columns);
    if (!rows) return problem(InstanceFault::IodViolation, "Rows (0028,0010)", "absent");
    if (!columns) return problem(InstanceFault::IodViolation, "Columns (0028,0011)", "absent");
    if (auto p = check_pixel_format(ds)) return p;
    long frames = 1;
    if (auto p = read_frames(ds, frames)) return p;
    const auto total_columns = get_int(ds, DCM_TotalPixelMatrixColumns);
    const auto total_rows = get_int(ds, DCM_TotalPixelMatrixRows);
    if ((!total_columns || !total_rows) && frames != 1)
        return problem(
            InstanceFault::IodViolation,
            !total_columns ? "Total Pixel Matrix Columns (0048,0006)" : "Total Pixel Matrix Rows (0048,0007)",
            "absent with " + std::to_string(frames) + " frames");
    const long tc = total_columns.value_or(*columns), tr = total_rows.value_or(*rows);
    if (auto p = check_image_size(*rows, *columns, tr, tc)) return p;
    if (auto p = check_tiling(ds, frames, *rows, *columns, tr, tc)) return p;
    return check_pixel_data(ds, transfer_syntax, frames, *rows, *columns);
}

std::optional<InstanceProblem> unparsable(const OFCondition& cond) {
    return problem(InstanceFault::CannotUnderstand, "data set", std::string("cannot be parsed: ") + cond.text());
}

}  // namespace

std::optional<InstanceProblem> check_image_size(long rows, long columns, long total_rows, long total_columns) {
    const std::pair<const char*, long> frame_sides[] = {{"Rows (0028,0010)", rows}, {"Columns (0028,0011)", columns}};
    for (const auto& [name, value] : frame_sides) {
        if (value < 1) return problem(InstanceFault::IodViolation, name, std::to_string(value) + " is below 1");
        if (value > kMaxFrameSide)
            return problem(InstanceFault::Unsupported, name,
                           std::to_string(value) + " exceeds " + std::to_string(kMaxFrameSide));
    }
    const std::pair<const char*, long> total_sides[] = {{"Total Pixel Matrix Rows (0048,0007)", total_rows},
                                                        {"Total Pixel Matrix Columns (0048,0006)", total_columns}};
    for (const auto& [name, value] : total_sides) {
        if (value < 1) return problem(InstanceFault::IodViolation, name, std::to_string(value) + " is below 1");
        if (value > kMaxTotalPixelMatrixSide)
            return problem(InstanceFault::Unsupported, name,
                           std::to_string(value) + " exceeds " + std::to_string(kMaxTotalPixelMatrixSide));
    }
    return std::nullopt;
}

std::optional<InstanceProblem> validate_instance_file(const std::string& path) {
    dcmtk::init_once();
    DcmFileFormat file;
    const OFCondition loaded = file.loadFile(path.c_str(), EXS_Unknown, EGL_noChange, kMaxReadLength, ERM_autoDetect);
    if (loaded.bad()) return unparsable(loaded);
    return validate(file);
}

std::optional<InstanceProblem> validate_instance_bytes(const std::uint8_t* data, std::size_t size) {
    // Through a file in memory, not DCMTK's buffer stream: from a buffer DCMTK loads every value at once,
    // allocating whatever length an element claims (a fuzzed 4 GiB one), where from a file it leaves long
    // values unread, as for a received instance.
    const int fd = ::memfd_create("scalestain-validate", MFD_CLOEXEC);
    if (fd < 0) throw std::bad_alloc();
    std::size_t written = 0;
    while (written < size) {
        const ssize_t n = ::write(fd, data + written, size - written);
        if (n <= 0) {
            ::close(fd);
            throw std::bad_alloc();
        }
        written += std::size_t(n);
    }
    auto problem = validate_instance_file("/proc/self/fd/" + std::to_string(fd));
    ::close(fd);
    return problem;
}

}  // namespace scalestain
