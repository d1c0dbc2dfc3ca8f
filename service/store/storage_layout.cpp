#include "service/store/storage_layout.hpp"

#include "pipeline/base/error.hpp"

namespace scalestain {

void check_uids(const InstanceMeta& meta) {
    const std::pair<const char*, const std::string*> uids[] = {
        {"SOP Instance UID", &meta.sop_instance_uid},
        {"SOP Class UID", &meta.sop_class_uid},
        {"Series Instance UID", &meta.series_instance_uid},
        {"Study Instance UID", &meta.study_instance_uid},
    };
    for (const auto& [name, value] : uids) {
        if (const std::string problem = uid_syntax_problem(*value); !problem.empty()) {
            throw Error(ErrorCode::InvalidArgument, std::string(name) + " is not a valid UID: " + problem);
        }
    }
}

std::string instance_relative_path(const InstanceMeta& meta) {
    return std::string(kInstancesFolder) + "/" + meta.study_instance_uid + "/" + meta.series_instance_uid + "/" +
           meta.sop_instance_uid + ".dcm";
}

std::string conflict_relative_path(const std::string& sop_instance_uid, const std::string& sha256) {
    return std::string(kConflictsFolder) + "/" + sop_instance_uid + "." + sha256.substr(0, 16) + ".dcm";
}

}  // namespace scalestain
