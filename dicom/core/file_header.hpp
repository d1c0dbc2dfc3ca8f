// Internal to dicom/ (includes DCMTK): the first step of every reading of a stored DICOM file, shared by
// describe_instance (instance_description.hpp) and read_instance_header (instance_header.hpp): the
// attributes before Pixel Data, with the SOP Class and Instance UIDs and the transfer syntax resolved the
// same way. Thread-safe.
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdatset.h>
#include <dcmtk/dcmdata/dcfilefo.h>

namespace scalestain {

struct FileHeader {
    std::unique_ptr<DcmFileFormat> file;  // values longer than 4 KiB are left in the file
    std::string sop_class_uid;            // of the data set, else of the file meta information
    std::string sop_instance_uid;         // likewise; may be empty
    std::string transfer_syntax_uid;      // of the file meta information, else detected from the encoding
    bool transfer_syntax_detected = false;

    DcmDataset& dataset() const { return *file->getDataset(); }
};

// Reads the Part 10 file (or bare data set of detectable encoding) at `path`, stopping before Pixel Data.
// Throws Error(CorruptData) "<path>: not a DICOM file (<reason>)" when DCMTK cannot parse it or it names no
// SOP Class.
FileHeader read_file_header(const std::string& path);

// "<name> (<uid>)" for a UID DCMTK knows, else the UID. Never throws but std::bad_alloc.
std::string uid_with_name(const std::string& uid);

// Throws Error(Unsupported) "<path>: SOP class <actual> is not <required>" (both with their names) when the
// two differ.
void require_sop_class(const std::string& path, const std::string& actual, std::string_view required);

}  // namespace scalestain
