# Slide conversion, used by the CLI and the daemon alike: a WSI series in, its Scale Stain derived series
# (and the blended preview) out; and the synthetic test slides with their ground truth.
scalestain_module(scalestain_convert convert
  PUBLIC scalestain_dicom scalestain_pipeline scalestain_platform)
