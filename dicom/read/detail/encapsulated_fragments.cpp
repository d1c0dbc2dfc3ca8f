#include "dicom/read/detail/encapsulated_fragments.hpp"

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcmetinf.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "dicom/core/dcmtk_util.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {

std::string loaded_transfer_syntax(DcmFileFormat& file) {
    std::string uid;
    if (DcmMetaInfo* meta = file.getMetaInfo()) uid = dcmtk::get_string(*meta, DCM_TransferSyntaxUID);
    if (uid.empty()) uid = DcmXfer(file.getDataset()->getOriginalXfer()).getXferID();
    return uid;
}

DcmPixelSequence& encapsulated_fragments(DcmPixelData& pixel_data, const std::string& transfer_syntax_uid) {
    E_TransferSyntax key = EXS_Unknown;
    const DcmRepresentationParameter* parameter = nullptr;
    pixel_data.getOriginalRepresentationKey(key, parameter);
    DcmPixelSequence* fragments = nullptr;
    if (pixel_data.getEncapsulatedRepresentation(key, parameter, fragments).bad() || fragments == nullptr)
        throw Error(ErrorCode::CorruptData, "pixel data is not encapsulated as " + transfer_syntax_uid);
    return *fragments;
}

}  // namespace scalestain
