#include "dicom/net/detail/query_dataset.hpp"

#include <memory>

#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcelem.h>
#include <dcmtk/dcmdata/dcvr.h>

#include "dicom/core/dcmtk_util.hpp"
#include "pipeline/base/error.hpp"

namespace scalestain {

Query query_from_identifier(DcmDataset& identifier) {
    Query query;
    const std::string level = dcmtk::get_string(identifier, DCM_QueryRetrieveLevel);
    if (level == "PATIENT") query.level = QueryLevel::Patient;
    else if (level == "STUDY") query.level = QueryLevel::Study;
    else if (level == "SERIES") query.level = QueryLevel::Series;
    else if (level == "IMAGE") query.level = QueryLevel::Image;
    else
        throw Error(ErrorCode::InvalidArgument, "query identifier has Query/Retrieve Level '" + level +
                                                    "' (expected PATIENT, STUDY, SERIES or IMAGE)");
    for (unsigned long i = 0; i < identifier.card(); ++i) {
        DcmElement* element = identifier.getElement(i);
        const DcmTag& tag = element->getTag();
        if (tag == DCM_QueryRetrieveLevel || tag == DCM_SpecificCharacterSet || element->ident() == EVR_SQ ||
            tag.getGroup() == 0x0000 || tag.getGroup() == 0x0002)
            continue;
        OFString value;
        if (element->getLength() > 0) element->getOFStringArray(value);
        query.keys.push_back({tag.getGroup(), tag.getElement(), DcmVR(element->ident()).getVRName(), value.c_str()});
    }
    return query;
}

void write_match_identifier(const QueryMatch& match, QueryLevel level, DcmDataset& out) {
    out.putAndInsertString(DCM_QueryRetrieveLevel, level_name(level));
    for (const QueryAttribute& a : match.attributes) {
        const DcmVR vr(a.vr.c_str());
        // Strings, and numbers given as their text (US, UL, FL, AT, ...: Rows as a return key); bulk data
        // and sequences cannot be written from a string.
        const DcmEVR evr = vr.getEVR();
        if (!vr.isStandard() || evr == EVR_SQ || evr == EVR_OB || evr == EVR_OW || evr == EVR_OF || evr == EVR_OD ||
            evr == EVR_OL || evr == EVR_OV || evr == EVR_UN) {
            throw Error(ErrorCode::InvalidArgument, "match attribute (" + std::to_string(a.group) + "," +
                                                        std::to_string(a.element) + ") has VR '" + a.vr +
                                                        "', not a string or number VR");
        }
        const DcmTag tag(a.group, a.element, vr);
        // The element of the tag's VR, its value parsed from the text unless empty (a return key the catalog
        // has no value for: DCMTK parses no number out of "").
        std::unique_ptr<DcmElement> element(DcmItem::newDicomElement(tag));
        if (!element) throw Error(ErrorCode::InvalidArgument, "writing a C-FIND match: no element for VR " + a.vr);
        if (!a.value.empty())
            dcmtk::check(element->putOFStringArray(a.value.c_str()), "writing a C-FIND match",
                         ErrorCode::InvalidArgument);
        dcmtk::check(out.insert(element.get(), OFTrue), "writing a C-FIND match", ErrorCode::InvalidArgument);
        element.release();  // the data set owns it now
    }
}

}  // namespace scalestain
