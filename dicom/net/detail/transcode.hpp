// Private to dicom/net (includes DCMTK): a stored file decoded to uncompressed pixel data, for a peer that
// does not accept the file's own transfer syntax (the store SCU and C-GET sub-operations).
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcfilefo.h>

namespace scalestain {

// The file at `path` with its data set in uncompressed `target` (Explicit or Implicit VR Little Endian),
// ready to be written or sent in that syntax. RLE, JPEG and JPEG-LS are decoded by DCMTK's registered
// decoders; JPEG 2000, which Debian's DCMTK cannot decode, frame by frame by pipeline/codecs/codec_j2k (8-bit gray
// or RGB frames only). The whole data set is held in memory. Throws Error(Unsupported) for pixel data that
// neither can decode (naming the transfer syntax), Error(CorruptData) for a file that cannot be read or
// whose frames do not decode. Thread-safe.
std::unique_ptr<DcmFileFormat> load_uncompressed(const std::string& path, std::string_view target);

}  // namespace scalestain
