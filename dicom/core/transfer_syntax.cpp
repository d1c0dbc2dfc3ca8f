#include "dicom/core/transfer_syntax.hpp"

namespace scalestain {

PixelEncoding transfer_syntax_kind(std::string_view uid) noexcept {
    if (uid == "1.2.840.10008.1.2" || uid == "1.2.840.10008.1.2.1" || uid == "1.2.840.10008.1.2.1.99")
        return PixelEncoding::Native;
    if (uid == "1.2.840.10008.1.2.4.50" || uid == "1.2.840.10008.1.2.4.51") return PixelEncoding::JpegBaseline;
    if (uid == "1.2.840.10008.1.2.4.90" || uid == "1.2.840.10008.1.2.4.91") return PixelEncoding::Jpeg2000;
    if (uid == kHtj2kLosslessUid || uid == kHtj2kLosslessRpclUid || uid == kHtj2kUid) return PixelEncoding::Htj2k;
    if (uid == "1.2.840.10008.1.2.4.80" || uid == "1.2.840.10008.1.2.4.81") return PixelEncoding::JpegLs;
    if (uid == "1.2.840.10008.1.2.5") return PixelEncoding::Rle;
    return PixelEncoding::Unsupported;
}

}  // namespace scalestain
