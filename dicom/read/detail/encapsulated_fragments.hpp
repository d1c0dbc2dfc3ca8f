// Internal to dicom/read (includes DCMTK): the transfer syntax and encapsulated fragments of a file DCMTK has
// loaded, for transfer syntaxes DCMTK knows and for those it does not (HTJ2K in DCMTK 3.6.7). Thread-safe
// for distinct files.
#pragma once

#include <string>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcpixseq.h>

namespace scalestain {

// The Transfer Syntax UID of the file's meta information, else the encoding DCMTK detected. DcmXfer of the
// dataset's original transfer syntax is no substitute: a UID DCMTK does not know reads as the encoding it
// detected (Explicit VR Little Endian).
std::string loaded_transfer_syntax(DcmFileFormat& file);

// The fragments of `pixel_data` as the file holds them. DCMTK keys them by the transfer syntax it read the
// file with, which for a UID it does not know is the detected Explicit VR Little Endian, so they are looked
// up by that key rather than by transfer_syntax_uid. Throws Error(CorruptData) naming `transfer_syntax_uid`
// when the pixel data is not encapsulated.
DcmPixelSequence& encapsulated_fragments(DcmPixelData& pixel_data, const std::string& transfer_syntax_uid);

}  // namespace scalestain
