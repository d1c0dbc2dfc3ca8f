// Internal to dicom/ (includes DCMTK): what an instance computed from a source series takes over from it:
// the Patient, Clinical Trial, Study, Specimen and slide-geometry attributes of a representative source
// instance, and the references back to the source instances. Used by the writers of series derived from
// a source: the Scale Stain maps (derived_dataset.hpp) and RGB series with a SourceSeriesDerivation
// (source_dataset.hpp).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcitem.h>

#include "dicom/write/derived_series_writer.hpp"

namespace scalestain {

// The header of the representative source instance: the data set up to Pixel Data, large values left on
// disk. Throws Error(NotFound) when the file does not exist, Error(CorruptData) when it is not DICOM.
std::unique_ptr<DcmFileFormat> load_source_header(const std::string& path);

// Copies the source's Patient, Clinical Trial (group 0012), General Study, Patient Study, Specimen,
// acquisition and slide-orientation attributes present in `source` into `dest`, then adds the Type 2
// attributes the source lacks, empty. Throws Error(Internal) if DCMTK refuses a value. As thread-safe as
// the two items.
void copy_source_modules(DcmItem& source, DcmItem& dest);

// Source Image Sequence (purpose: source image for image processing operation) and the Common Instance
// Reference module (Referenced Series Sequence, grouped by series; instances of another study under
// Studies Containing Other Referenced Instances) for `refs`, written into `dataset` of study
// `study_instance_uid`. Throws Error(Internal) if DCMTK refuses a value.
void put_source_references(DcmItem& dataset, const std::vector<SourceInstanceRef>& refs,
                           const std::string& study_instance_uid);

}  // namespace scalestain
