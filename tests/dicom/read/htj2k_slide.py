"""Writes an HTJ2K copy of a single-instance slide with tools that share no code with scalestain: pydicom reads
the frames and writes the file, OpenJPH's ojph_compress codes each frame (lossless, reversible colour
transform: YBR_RCT).

Usage: htj2k_slide.py SOURCE.dcm OUT.dcm WORK_DIR
"""
import os
import subprocess
import sys

import numpy as np
import pydicom
from pydicom._uid_dict import UID_dictionary
from pydicom.encaps import encapsulate

HTJ2K_LOSSLESS = "1.2.840.10008.1.2.4.201"
# pydicom 2.3 knows no HTJ2K transfer syntax: registered so that it writes encapsulated pixel data.
UID_dictionary[HTJ2K_LOSSLESS] = (
    "High-Throughput JPEG 2000 Image Compression (Lossless Only)", "Transfer Syntax", "", "", "HTJ2KLossless")

source, out, work = sys.argv[1:4]
ds = pydicom.dcmread(source)
frames = ds.pixel_array
if frames.ndim == 3:
    frames = frames[None]
coded = []
for i, frame in enumerate(frames):
    ppm, j2c = os.path.join(work, f"frame{i}.ppm"), os.path.join(work, f"frame{i}.j2c")
    with open(ppm, "wb") as f:
        f.write(b"P6\n%d %d\n255\n" % (frame.shape[1], frame.shape[0]))
        f.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
    subprocess.run(["ojph_compress", "-reversible", "true", "-i", ppm, "-o", j2c], check=True, capture_output=True)
    with open(j2c, "rb") as f:
        coded.append(f.read())
ds.PixelData = encapsulate(coded, has_bot=True)
ds["PixelData"].VR = "OB"
ds.PhotometricInterpretation = "YBR_RCT"
ds.PlanarConfiguration = 0
ds.file_meta.TransferSyntaxUID = HTJ2K_LOSSLESS
ds.is_little_endian, ds.is_implicit_VR = True, False
ds.save_as(out, write_like_original=False)
