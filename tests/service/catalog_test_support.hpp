// Helpers for the query/retrieve and forwarding tests: a store filled with real DICOM files from
// tests/data/dicom, their identifying attributes read by the dicom/ header reader.
#pragma once

#include <filesystem>
#include <string>

#include "dicom/core/instance_header.hpp"
#include "service/jobs/instance_intake.hpp"
#include "service/store/instance_records.hpp"
#include "service/store/instance_store.hpp"

namespace scalestain::test {

inline std::string data_file(const std::string& name) { return std::string(SCALESTAIN_TEST_DATA) + "/dicom/" + name; }

inline InstanceMeta meta_of(const std::string& path) { return instance_meta(read_instance_header(path), ""); }

// Copies tests/data/dicom/`name` into `store` as a received instance; returns its attributes.
inline InstanceMeta store_data_file(InstanceStore& store, const std::string& name) {
    const std::string temp = store.new_temp_path();
    std::filesystem::copy_file(data_file(name), temp);
    InstanceMeta meta = meta_of(data_file(name));
    store.store(temp, meta);
    return meta;
}

}  // namespace scalestain::test
