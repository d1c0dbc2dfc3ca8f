// Private to the dicom/ module (includes DCMTK): conversion between C-FIND identifiers and the plain query
// types of dicom_server.hpp.
#pragma once

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdatset.h>

#include "dicom/net/dicom_server.hpp"

namespace scalestain {

// The query of identifier `identifier`: its Query/Retrieve Level and every other attribute as a key
// (sequences are skipped: Study Root matching does not use them). Throws Error(InvalidArgument) when the
// level is absent or not PATIENT, STUDY, SERIES or IMAGE. Thread-safe.
Query query_from_identifier(DcmDataset& identifier);

// The response identifier of `match` at `level`: its attributes plus Query/Retrieve Level. Throws
// Error(InvalidArgument) for an attribute whose VR is neither a string nor a number VR DCMTK knows (bulk
// data, sequences). Thread-safe.
void write_match_identifier(const QueryMatch& match, QueryLevel level, DcmDataset& out);

}  // namespace scalestain
