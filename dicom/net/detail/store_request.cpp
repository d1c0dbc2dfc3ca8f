#include "dicom/net/detail/store_request.hpp"

namespace scalestain {

T_DIMSE_C_StoreRQ store_request(T_ASC_Association& assoc, const std::string& sop_class,
                                const std::string& sop_instance) {
    T_DIMSE_C_StoreRQ request{};
    request.MessageID = assoc.nextMsgID++;
    OFStandard::strlcpy(request.AffectedSOPClassUID, sop_class.c_str(), sizeof(request.AffectedSOPClassUID));
    OFStandard::strlcpy(request.AffectedSOPInstanceUID, sop_instance.c_str(), sizeof(request.AffectedSOPInstanceUID));
    request.DataSetType = DIMSE_DATASET_PRESENT;
    request.Priority = DIMSE_PRIORITY_MEDIUM;
    return request;
}

}  // namespace scalestain
