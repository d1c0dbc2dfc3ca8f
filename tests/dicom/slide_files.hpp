// Test helpers for the slide reader tests: where the test files are, a scratch folder (temp_dir.hpp), and variants of
// real files written with DCMTK (edited attributes) or with DCMTK's command-line tools (other transfer
// syntaxes), so that every layout the reader handles is checked against pixels of a real slide.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcuid.h>

#include "temp_dir.hpp"

namespace slide_files {

// Throws when a DCMTK call made while building a test file fails.
inline void require(bool ok) {
    if (!ok) throw std::runtime_error("DCMTK call failed while building a test file");
}

inline std::string data_file(const std::string& name) { return std::string(SCALESTAIN_TEST_DATA) + "/dicom/" + name; }
inline std::string shared_path(const std::string& name) { return std::string(SCALESTAIN_SHARED_DATA) + "/" + name; }
inline bool shared_exists(const std::string& name) { return std::filesystem::exists(shared_path(name)); }

using TempDir = scalestain::test::TempDir;

// Loads `source` completely, lets `edit` change its dataset, and saves it to `target` in the source's
// transfer syntax. Throws std::runtime_error when DCMTK fails.
inline void write_variant(const std::string& source, const std::string& target,
                          const std::function<void(DcmDataset&)>& edit) {
    DcmFileFormat file;
    if (file.loadFile(source.c_str()).bad()) throw std::runtime_error("cannot load " + source);
    if (file.loadAllDataIntoMemory().bad()) throw std::runtime_error("cannot load pixels of " + source);
    DcmDataset& ds = *file.getDataset();
    edit(ds);
    const E_TransferSyntax xfer = ds.getOriginalXfer();
    if (file.saveFile(target.c_str(), xfer).bad()) throw std::runtime_error("cannot save " + target);
}

// A new SOP Instance UID, so that a variant is not taken for a re-send of its source.
inline void new_instance_uid(DcmDataset& ds) {
    char uid[100];
    dcmGenerateUniqueIdentifier(uid, SITE_INSTANCE_UID_ROOT);
    ds.putAndInsertString(DCM_SOPInstanceUID, uid);
}

// Runs a DCMTK command-line tool (output discarded); true when it exited with 0.
inline bool run_tool(const std::string& command) { return std::system((command + " >/dev/null 2>&1").c_str()) == 0; }

// Per-frame positions: frame f placed at tile 11 - f (reversed), except frame 0 placed outside the matrix.
inline void make_sparse(DcmDataset& ds, bool declare) {
    if (declare) ds.putAndInsertString(DCM_DimensionOrganizationType, "TILED_SPARSE");
    else delete ds.remove(DCM_DimensionOrganizationType);
    for (int f = 0; f < 12; ++f) {
        DcmItem* groups = nullptr;
        require(ds.findOrCreateSequenceItem(DCM_PerFrameFunctionalGroupsSequence, groups, f).good());
        DcmItem* position = nullptr;
        require(groups->findOrCreateSequenceItem(DCM_PlanePositionSlideSequence, position, 0).good());
        const int tile = 11 - f;
        const long x = f == 0 ? 5000 : (tile % 4) * 256 + 1;
        const long y = f == 0 ? 5000 : (tile / 4) * 256 + 1;
        position->putAndInsertSint32(DCM_ColumnPositionInTotalImagePixelMatrix, Sint32(x));
        position->putAndInsertSint32(DCM_RowPositionInTotalImagePixelMatrix, Sint32(y));
    }
}

// Splits w2d_raw into a concatenation of two instances (frames 0-6 and 7-11).
inline void write_concatenation(const TempDir& dir) {
    for (int part = 0; part < 2; ++part) {
        const int first = part == 0 ? 0 : 7;
        const int count = part == 0 ? 7 : 5;
        write_variant(
            data_file("w2d_raw.dicom"), dir.file("part" + std::to_string(part) + ".dcm"), [&](DcmDataset& ds) {
                const Uint8* pixels = nullptr;
                unsigned long size = 0;
                require(ds.findAndGetUint8Array(DCM_PixelData, pixels, &size).good());
                const unsigned long frame_bytes = 256 * 256 * 3;
                const std::vector<Uint8> slice(pixels + first * frame_bytes, pixels + (first + count) * frame_bytes);
                ds.putAndInsertUint8Array(DCM_PixelData, slice.data(), slice.size());
                ds.putAndInsertString(DCM_NumberOfFrames, std::to_string(count).c_str());
                ds.putAndInsertString(DCM_ConcatenationUID, "1.2.826.0.1.3680043.10.543.77");
                ds.putAndInsertUint16(DCM_InConcatenationNumber, Uint16(part + 1));
                ds.putAndInsertUint32(DCM_ConcatenationFrameOffsetNumber, Uint32(first));
                slide_files::new_instance_uid(ds);
            });
    }
}

}  // namespace slide_files
