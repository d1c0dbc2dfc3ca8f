# The DCMTK adapter: the only module that includes DCMTK headers. Its public headers speak in plain types
# (levels, tiles, UIDs); DcmDataset and OFCondition stay inside its .cpp files and dicom/core/dcmtk_util.hpp.
#   core/   what reading, writing and the network share: UIDs, transfer syntaxes, headers, stain metadata
#   read/   a series as a pyramid of levels, frame sources and decoders
#   write/  derived and source series writers, frame encoders
#   net/    the DICOM server (C-ECHO, C-STORE, C-FIND, C-MOVE, C-GET), the store SCU, DIMSE statuses; it sends
#           instances a peer cannot take as stored through read/'s transcoder
set(DCMTK_LIBS DCMTK::dcmdata DCMTK::dcmjpeg DCMTK::dcmjpls DCMTK::dcmimgle DCMTK::dcmnet DCMTK::ofstd
  DCMTK::oflog)
scalestain_module(scalestain_dicom_core dicom/core PUBLIC scalestain_codecs nlohmann_json::nlohmann_json
  PRIVATE ${DCMTK_LIBS})
scalestain_module(scalestain_dicom_read dicom/read PUBLIC scalestain_dicom_core
  PRIVATE ${DCMTK_LIBS})
scalestain_module(scalestain_dicom_write dicom/write PUBLIC scalestain_dicom_core PRIVATE ${DCMTK_LIBS})
# The network also speaks DICOM TLS: DCMTK's dcmtls over OpenSSL (net/detail/tls_layer.hpp).
find_package(OpenSSL REQUIRED)
scalestain_module(scalestain_dicom_net dicom/net PUBLIC scalestain_dicom_core PRIVATE scalestain_dicom_read ${DCMTK_LIBS} DCMTK::dcmtls
  OpenSSL::SSL)
# Everything DICOM, for the programs and tests that use all of it.
add_library(scalestain_dicom INTERFACE)
target_link_libraries(scalestain_dicom INTERFACE
  scalestain_dicom_read scalestain_dicom_write scalestain_dicom_net scalestain_dicom_core)
