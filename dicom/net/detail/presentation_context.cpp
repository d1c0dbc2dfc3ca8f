#include "dicom/net/detail/presentation_context.hpp"

#include "dicom/core/transfer_syntax.hpp"

namespace scalestain {

std::vector<std::string> unchanged_syntaxes(const std::string& syntax) {
    std::vector<std::string> out{syntax};
    if (transfer_syntax_kind(syntax) == PixelEncoding::Native) {
        for (const char* uncompressed : {kExplicitVrLittleEndian, kImplicitVrLittleEndian})
            if (syntax != uncompressed) out.push_back(uncompressed);
    }
    return out;
}

T_ASC_PresentationContextID accepted_context(T_ASC_Association* assoc, const std::string& sop_class,
                                             const std::vector<std::string>& syntaxes) {
    for (const std::string& syntax : syntaxes) {
        const T_ASC_PresentationContextID id =
            ASC_findAcceptedPresentationContextID(assoc, sop_class.c_str(), syntax.c_str());
        T_ASC_PresentationContext context;
        if (id != 0 && ASC_findAcceptedPresentationContext(assoc->params, id, &context).good() &&
            syntax == context.acceptedTransferSyntax)
            return id;
    }
    return 0;
}

}  // namespace scalestain
