# What the operating system and its libraries offer every program: whole-file reads and atomic writes,
# durable folder and rename steps, free space, SHA-256 content digests (OpenSSL's libcrypto), the one JSON
# string spelling (json_quote.hpp). No DICOM, no pixels; the layers above (dicom, convert, service) use it.
find_package(OpenSSL REQUIRED)
scalestain_module(scalestain_platform platform PUBLIC scalestain_pipeline PRIVATE OpenSSL::Crypto)
