#include "dicom/write/detail/instance_file.hpp"

#include <algorithm>
#include <cerrno>
#include <filesystem>

#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/write/detail/output_file.hpp"
#include "dicom/write/detail/wsi_dataset_common.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {

std::size_t write_instance_header(std::unique_ptr<DcmDataset> dataset, const std::string& path, FrameCodec codec) {
    DcmFileFormat file(dataset.release(), OFFalse);
    const E_TransferSyntax xfer = DcmXfer(std::string(transfer_syntax_uid(codec)).c_str()).getXfer();
    errno = 0;
    const OFCondition cond = file.saveFile(path.c_str(), xfer, EET_ExplicitLength, EGL_withoutGL);
    // DCMTK's condition carries no errno, but its failed open or write leaves errno set: a storage that
    // refuses the file or is full is classified as every other write (errno_code), anything else is Io.
    if (cond.bad()) throw Error(errno ? errno_code(errno) : ErrorCode::Io, "cannot write " + path + ": " + cond.text());
    return std::filesystem::file_size(path);
}

void patch_compression_ratio(const std::string& path, std::size_t header_bytes, double ratio) {
    File file = open_file(path, "r+b");
    std::string header(header_bytes, '\0');
    if (std::fread(header.data(), 1, header.size(), file.get()) != header.size())
        throw Error(ErrorCode::Io, "cannot read back the header of " + path);
    // (0028,2112) DS in Explicit VR Little Endian; the placeholder ends its value.
    const std::string tag(
        "\x28\x00\x12\x21"
        "DS",
        6);
    const std::size_t at = header.find(tag);
    if (at == std::string::npos || at + 8 > header.size())
        throw Error(ErrorCode::Internal, "no Lossy Image Compression Ratio in the header of " + path);
    const std::size_t length = std::uint8_t(header[at + 6]) | std::size_t(std::uint8_t(header[at + 7])) << 8;
    std::size_t value_end = at + 8 + length;
    if (value_end > header.size() || length < 16)
        throw Error(ErrorCode::Internal, "no ratio placeholder in the header of " + path);
    if (header[value_end - 1] == ' ') --value_end;  // the padding of a value of odd length
    const std::size_t placeholder = value_end - 16;
    if (header.compare(placeholder, 16, kRatioPlaceholder) != 0)
        throw Error(ErrorCode::Internal, "no ratio placeholder in the header of " + path);
    std::string text = dcmtk::ds(ratio);
    text.resize(16, ' ');  // DS may carry trailing spaces
    seek_to(file.get(), (long long)(placeholder), path);
    write_bytes(file.get(), text.data(), text.size(), path);
    close_file(file, path);
}

void publish_instance(const std::string& part_path, const std::string& final_path, std::size_t header_bytes,
                      FrameCodec codec, double raw_bytes, std::uint64_t stored_bytes) {
    if (is_lossy(codec))
        patch_compression_ratio(part_path, header_bytes, raw_bytes / double(std::max<std::uint64_t>(stored_bytes, 1)));
    std::error_code ec;
    std::filesystem::rename(part_path, final_path, ec);
    if (ec) throw Error(errno_code(ec.value()), "cannot rename " + part_path + ": " + ec.message());
}

}  // namespace scalestain
