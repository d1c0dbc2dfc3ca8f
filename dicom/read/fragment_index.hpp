// Private to the dicom/ module: which fragments of encapsulated pixel data make up each frame.
#pragma once

#include <vector>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcfcache.h>
#include <dcmtk/dcmdata/dcitem.h>
#include <dcmtk/dcmdata/dcpixseq.h>
#include <dcmtk/dcmdata/dcpxitem.h>

#include "dicom/core/transfer_syntax.hpp"

namespace scalestain {

// Fragments of one frame: items [first_item, first_item + item_count) of the pixel sequence, where item
// 0 is the Basic Offset Table.
struct FragmentRange {
    Uint32 first_item = 0;
    Uint32 item_count = 0;
};

struct FragmentIndex {
    std::vector<DcmPixelItem*> items;   // every item of the sequence, owned by it; [0] is the offset table
    std::vector<FragmentRange> frames;  // one per frame
};

// Indexes `fragments` for `number_of_frames` frames: from the Extended Offset Table of `dataset`, else the
// Basic Offset Table, else one fragment per frame when the counts agree, else a new frame at every
// fragment that starts with the codec's start marker (JPEG SOI FFD8, JPEG 2000 SOC FF4F; read through
// `cache`). Throws Error(CorruptData) when no fragments exist or the markers give another frame count.
// Items are collected in one pass: DCMTK's indexed item access walks the list from its start.
FragmentIndex index_fragments(DcmPixelSequence& fragments, DcmItem& dataset, int number_of_frames,
                              PixelEncoding encoding, DcmFileCache& cache);

}  // namespace scalestain
