// Private to dicom/net (includes DCMTK): the C-STORE request of one instance, for the store SCU and for the
// C-GET sub-operations of the server alike.
#pragma once

#include <string>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmnet/assoc.h>
#include <dcmtk/dcmnet/dimse.h>

namespace scalestain {

// A C-STORE request for (sop_class, sop_instance) with the association's next message ID, a data set
// present and medium priority. Advances assoc->nextMsgID.
T_DIMSE_C_StoreRQ store_request(T_ASC_Association& assoc, const std::string& sop_class,
                                const std::string& sop_instance);

}  // namespace scalestain
