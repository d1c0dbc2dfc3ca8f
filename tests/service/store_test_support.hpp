// Helpers for the store tests: the code of a thrown Error (error_code.hpp), a temporary folder (temp_dir.hpp), instance
// files with a tiny text header that a fake header reader parses, and byte comparison.
#pragma once

#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <sstream>
#include <string>

#include "pipeline/base/error.hpp"
#include "service/store/instance_records.hpp"
#include "error_code.hpp"
#include "temp_dir.hpp"

namespace scalestain::test {

inline InstanceMeta make_meta(const std::string& study, const std::string& series, const std::string& sop) {
    InstanceMeta m;
    m.sop_class_uid = "1.2.840.10008.5.1.4.1.1.77.1.6";
    m.sop_instance_uid = sop;
    m.series_instance_uid = series;
    m.study_instance_uid = study;
    m.patient_id = "P-" + study;
    m.patient_name = "Doe^Jane";
    m.study_date = "20240131";
    m.study_time = "101500";
    m.study_description = "Biopsy";
    m.accession_number = "ACC1";
    m.modality = "SM";
    m.series_description = "Ki-67";
    m.series_number = 3;
    m.instance_number = 1;
    m.transfer_syntax_uid = "1.2.840.10008.1.2.4.50";
    m.calling_ae = "SCANNER";
    return m;
}

// File contents: a one-line header naming the UIDs, then `payload_size` pseudo-random bytes from `seed`.
inline std::string instance_bytes(const InstanceMeta& m, std::size_t payload_size, unsigned seed) {
    std::string bytes =
        "FAKEDICOM " + m.study_instance_uid + " " + m.series_instance_uid + " " + m.sop_instance_uid + "\n";
    std::mt19937 rng(seed);
    for (std::size_t i = 0; i < payload_size; ++i) bytes.push_back(char(rng() & 0xff));
    return bytes;
}

inline void write_bytes(const std::string& path, const std::string& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), std::streamsize(bytes.size()));
    out.close();
    if (!out) throw std::runtime_error("cannot write " + path);
}

// A JPEG-compressed DICOM file's `bytes` with one byte of its last frame's entropy-coded data changed (no
// marker touched, nothing the intake checks): the same SOP Instance UID, other content.
inline std::string with_jpeg_byte_changed(std::string bytes) {
    for (std::size_t at = bytes.size() - 2000; at > 0; --at) {
        const auto here = static_cast<unsigned char>(bytes[at]), before = static_cast<unsigned char>(bytes[at - 1]);
        if (here < 0xFE && before != 0xFF) {
            bytes[at] = char(here ^ 0x01);
            return bytes;
        }
    }
    ADD_FAILURE() << "no byte to change";
    return bytes;
}

inline std::string read_bytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

// Parses the header written by instance_bytes(); the rest of the attributes are those of make_meta().
inline InstanceMeta fake_header_reader(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::string magic, study, series, sop;
    in >> magic >> study >> series >> sop;
    if (magic != "FAKEDICOM") throw Error(ErrorCode::CorruptData, path + " is not an instance");
    InstanceMeta m = make_meta(study, series, sop);
    m.calling_ae = "";
    return m;
}

}  // namespace scalestain::test
