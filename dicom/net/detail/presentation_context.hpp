// Private to the dicom/ module (includes DCMTK): which accepted presentation context a stored file goes
// out on, for the C-STORE SCU and for C-GET sub-operations alike.
#pragma once

#include <string>
#include <vector>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmnet/assoc.h>

namespace scalestain {

inline constexpr const char* kExplicitVrLittleEndian = "1.2.840.10008.1.2.1";
inline constexpr const char* kImplicitVrLittleEndian = "1.2.840.10008.1.2";

// The transfer syntaxes a file stored in `syntax` can be sent in without touching its pixel data: its own
// and, for an uncompressed file, Explicit and Implicit VR Little Endian too (DCMTK re-encodes the data set,
// the values stay identical). Most wanted first. Thread-safe.
std::vector<std::string> unchanged_syntaxes(const std::string& syntax);

// The accepted presentation context of `sop_class` whose transfer syntax comes first in `syntaxes`; 0 when
// no accepted context of the class has any of them. (DCMTK's own lookup falls back to any context of the
// class, whatever its syntax.) Reads `assoc` only; not thread-safe with respect to changes to it.
T_ASC_PresentationContextID accepted_context(T_ASC_Association* assoc, const std::string& sop_class,
                                             const std::vector<std::string>& syntaxes);

}  // namespace scalestain
