// Where things go under a storage root (see instance_store.hpp for the layout) and the check that makes
// UIDs safe as path components. Pure functions, thread-safe.
#pragma once

#include <string>
#include <string_view>

#include "dicom/core/uid_syntax.hpp"
#include "service/store/instance_records.hpp"

namespace scalestain {

inline constexpr const char* kInstancesFolder = "instances";
inline constexpr const char* kConflictsFolder = "conflicts";
inline constexpr const char* kTempFolder = "tmp";

// Throws Error(InvalidArgument) naming the attribute and why (dicom/core/uid_syntax.hpp) when any of the SOP Instance,
// SOP Class, Series or Study UID of `meta` is not a valid UID.
void check_uids(const InstanceMeta& meta);

// "instances/<study>/<series>/<sop>.dcm", relative to the root.
std::string instance_relative_path(const InstanceMeta& meta);

// "conflicts/<sop>.<first 16 digits of sha256>.dcm", relative to the root.
std::string conflict_relative_path(const std::string& sop_instance_uid, const std::string& sha256);

}  // namespace scalestain
