#include "dicom/write/detail/instance_file.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <filesystem>

#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "dicom/core/dcmtk_util.hpp"
#include "dicom/write/detail/output_file.hpp"
#include "dicom/write/detail/wsi_dataset_common.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {
namespace {

std::uint32_t u32le(const std::string& b, std::size_t at) {
    return std::uint32_t(std::uint8_t(b[at])) | std::uint32_t(std::uint8_t(b[at + 1])) << 8 |
           std::uint32_t(std::uint8_t(b[at + 2])) << 16 | std::uint32_t(std::uint8_t(b[at + 3])) << 24;
}
std::uint16_t u16le(const std::string& b, std::size_t at) {
    return std::uint16_t(std::uint8_t(b[at]) | std::uint8_t(b[at + 1]) << 8);
}
void put_u32le(std::string& b, std::size_t at, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) b[at + std::size_t(i)] = char(std::uint8_t(v >> (8 * i)));
}

// Replaces the Transfer Syntax UID (0002,0010) of the Part 10 file at `path` (preamble, "DICM", a meta group
// in Explicit VR Little Endian that starts with its group length, as DCMTK writes it) with `uid`, and
// corrects the group length (0002,0000). The file is the instance's header only, so it is rewritten whole.
void replace_meta_transfer_syntax(const std::string& path, std::string uid) {
    if (uid.size() % 2) uid.push_back('\0');  // UI values are padded with a NUL to even length
    std::string bytes;
    {
        File in = open_file(path, "rb");
        char buffer[65536];
        for (std::size_t n; (n = std::fread(buffer, 1, sizeof buffer, in.get())) > 0;) bytes.append(buffer, n);
    }
    auto broken = [&](const char* what) {
        return Error(ErrorCode::Internal, "cannot set the transfer syntax of " + path + ": " + what);
    };
    if (bytes.size() < 144 || bytes.compare(128, 4, "DICM") != 0 || u16le(bytes, 132) != 0x0002 ||
        u16le(bytes, 134) != 0x0000)
        throw broken("no meta information group length");
    const std::size_t group_length_value = 140;  // tag 4, "UL" 2, length 2
    std::size_t at = 144;
    while (at + 8 <= bytes.size() && u16le(bytes, at) == 0x0002) {
        const std::uint16_t element = u16le(bytes, at + 2);
        const std::string vr = bytes.substr(at + 4, 2);
        const bool long_length = vr == "OB" || vr == "OW" || vr == "SQ" || vr == "UN" || vr == "UT";
        const std::size_t header = long_length ? 12 : 8;
        if (at + header > bytes.size()) break;
        const std::size_t length = long_length ? u32le(bytes, at + 8) : u16le(bytes, at + 6);
        if (element == 0x0010) {
            if (vr != "UI") throw broken("Transfer Syntax UID is not UI");
            bytes.replace(at + header, length, uid);
            bytes[at + 6] = char(uid.size() & 0xFF);
            bytes[at + 7] = char(uid.size() >> 8);
            put_u32le(bytes, group_length_value, std::uint32_t(u32le(bytes, group_length_value) + uid.size() - length));
            File out = open_file(path, "wb");
            write_bytes(out.get(), bytes.data(), bytes.size(), path);
            close_file(out, path);
            return;
        }
        at += header + length;
    }
    throw broken("no Transfer Syntax UID");
}

}  // namespace

std::size_t write_instance_header(std::unique_ptr<DcmDataset> dataset, const std::string& path, FrameCodec codec) {
    DcmFileFormat file(dataset.release(), OFFalse);
    const std::string uid(transfer_syntax_uid(codec));
    E_TransferSyntax xfer = DcmXfer(uid.c_str()).getXfer();
    // DCMTK 3.6.7 knows no HTJ2K transfer syntax and refuses to write one. The header holds no pixel data
    // (the frames are appended raw, pixel_data_stream.hpp), and every encapsulated syntax encodes the rest
    // alike (Explicit VR Little Endian): it is written as JPEG 2000, and the meta information's UID replaced.
    const bool unknown_to_dcmtk = xfer == EXS_Unknown;
    if (unknown_to_dcmtk) xfer = EXS_JPEG2000LosslessOnly;
    errno = 0;
    const OFCondition cond = file.saveFile(path.c_str(), xfer, EET_ExplicitLength, EGL_withoutGL);
    // DCMTK's condition carries no errno, but its failed open or write leaves errno set: a storage that
    // refuses the file or is full is classified as every other write (errno_code), anything else is Io.
    if (cond.bad()) throw Error(errno ? errno_code(errno) : ErrorCode::Io, "cannot write " + path + ": " + cond.text());
    if (unknown_to_dcmtk) replace_meta_transfer_syntax(path, uid);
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
