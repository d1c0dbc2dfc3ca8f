# Three modules, bottom up:
#   base/    what every layer uses: the error type (error.hpp), the thread pool, and what the operating system
#            and its libraries offer every program (whole-file reads and atomic writes, durable folder and
#            rename steps, free space, SHA-256 digests from OpenSSL's libcrypto, the one JSON string spelling,
#            TLS settings). No DICOM, no pixels.
#   ./       pure image processing: pixels in, pixels out. No DCMTK, no sockets, no files.
#   codecs/  JPEG, JPEG 2000, HTJ2K, PNG and RLE coding of those pixels: the only module that includes the codec
#            libraries.
# tests/scripts/check_module_boundaries.sh checks the includes.
find_package(OpenSSL REQUIRED)
scalestain_module(scalestain_base pipeline/base PUBLIC Threads::Threads PRIVATE OpenSSL::Crypto)
scalestain_module(scalestain_pipeline pipeline PUBLIC scalestain_base)
scalestain_module(scalestain_codecs pipeline/codecs PUBLIC scalestain_pipeline
  PRIVATE PkgConfig::TURBOJPEG PkgConfig::OPENJPEG OpenJPH::openjph PNG::PNG)
