"""`scalestain convert --preview SENSITIVITY,BLEND`: the blended RGB preview series.

On tests/data/dicom/w2d_raw.dicom (uncompressed, so the reference original is exact):
  - An unknown sensitivity label: non-zero exit, one stderr line naming it and listing the available labels
    (the first listed is the one previewed below).
  - --preview LABEL,0.5 (with --keep-start-level): a preview series with the derived pyramid's level sizes; each level, decoded from
    JPEG, equals within JPEG tolerance (mean |diff| < 3, max < 40 from the expected pixels put through
    pillow's JPEG encoder at the same quality and tiling, and no further from the exact expected pixels
    than pillow's JPEG is, + 0.5 on the mean) the blend computed here in numpy from
    pipeline/blend.hpp's documented formula: the derived importance level (read losslessly), the source's
    start level mean-subsampled 2x2 (round half up, odd edges over the pixels that exist), the stain colour
    of `scalestain stains`, and the factor 0.5 x zoom_fade(2^k, 1, 2^(n-1)) quantised to 1/2000. The check
    is shown to matter: the overview does not pass it against the plain original, nor level 1 against
    the blend without the zoom fade.
  - --preview LABEL,0: every level is the mean-subsampled original.
  - Without --keep-start-level (the default) the preview files are byte-identical to those above.
  - Metadata: VL WSI, TILED_FULL, JPEG baseline, Image Type DERIVED\\PRIMARY\\VOLUME\\NONE at the start
    level, the documented Series Description, the source's study, patient and Frame of Reference, Source
    Image Sequence and Referenced Series Sequence naming the source instances.
  - dciodvfy (dicom3tools) reports no line starting with "Error" for any preview instance.
"""
import glob
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

DATETIME = "20240102030405"
MEAN_MAX = 3.0
PEAK_MAX = 40
EXCESS_MAX = 0.5


def meanpool2(a):
    """pipeline/subsample.hpp mean_subsample_2x2: round-half-up mean of the 4, 2 or 1 pixels that exist."""
    import numpy as np
    h, w = a.shape[:2]
    ph, pw = h + h % 2, w + w % 2
    total = np.zeros((ph, pw, 3), np.int64)
    count = np.zeros((ph, pw, 1), np.int64)
    total[:h, :w] = a
    count[:h, :w] = 1
    s = total.reshape(ph // 2, 2, pw // 2, 2, 3).sum(axis=(1, 3))
    n = count.reshape(ph // 2, 2, pw // 2, 2, 1).sum(axis=(1, 3))
    return ((2 * s + n) // (2 * n)).astype(np.uint8)


def convert(cli, src, out, preview):
    # With the start levels, so that every preview level has the importance level it blends in the output
    # (the preview itself always holds its start level).
    return lib.convert(cli, [src], out, "--preview", preview, "--keep-start-level", "--content-datetime", DATETIME)


def preview_levels(out, label):
    folders = glob.glob(os.path.join(out, "*", "preview-" + label.replace(" ", "-")))
    if len(folders) != 1:
        return None
    return lib.group_levels(lib.read_instances(lib.dicom_files(folders[0])))


def jpeg_like_preview(a, tile_rows, tile_columns, quality=90):
    """`a` as the preview stores it, through an independent JPEG encoder (pillow): tile by tile, each padded
    with white to the full tile, baseline 4:2:0 at `quality`, decoded back. JPEG's error on these noisy
    slides reaches tens of grey levels at single pixels, so pixels are compared against what JPEG keeps."""
    import io
    import numpy as np
    from PIL import Image
    h, w = a.shape[:2]
    out = np.zeros_like(a)
    for r in range(0, h, tile_rows):
        for c in range(0, w, tile_columns):
            block = a[r:r + tile_rows, c:c + tile_columns]
            tile = np.full((tile_rows, tile_columns, 3), 255, np.uint8)
            tile[:block.shape[0], :block.shape[1]] = block
            buffer = io.BytesIO()
            Image.fromarray(tile).save(buffer, "JPEG", quality=quality, subsampling=2)
            decoded = np.asarray(Image.open(io.BytesIO(buffer.getvalue())).convert("RGB"))
            out[r:r + block.shape[0], c:c + block.shape[1]] = decoded[:block.shape[0], :block.shape[1]]
    return out


def matches(got, want, tile_rows, tile_columns):
    """(ok, text): got (decoded preview pixels) against the exact expected pixels `want`: within
    MEAN_MAX / PEAK_MAX of want as pillow's JPEG keeps it, and no further from want itself than pillow's
    JPEG is, give or take EXCESS_MAX on the mean."""
    import numpy as np
    if got.shape != want.shape:
        return False, f"shape {got.shape}, expected {want.shape}"
    jpeg = jpeg_like_preview(want, tile_rows, tile_columns).astype(int)
    diff = np.abs(got.astype(int) - jpeg)
    own = np.abs(got.astype(int) - want.astype(int)).mean()
    pillow = np.abs(jpeg - want.astype(int)).mean()
    ok = diff.mean() < MEAN_MAX and diff.max() < PEAK_MAX and own <= pillow + EXCESS_MAX
    return ok, (f"vs JPEG of the expected: mean |diff| {diff.mean():.3f} (< {MEAN_MAX}), max {diff.max()} "
                f"(< {PEAK_MAX}); vs the exact expected: mean {own:.3f}, pillow's JPEG {pillow:.3f}")


def compare(fail, name, got, want, tile_rows, tile_columns):
    ok, text = matches(got, want, tile_rows, tile_columns)
    print(f"{name}: {text}")
    fail.check(ok, f"{name}: {text}")


def main():
    args = lib.parse_args()
    lib.require_modules()
    import numpy as np
    fail = lib.Failures()
    src = os.path.join(args.data, "dicom", "w2d_raw.dicom")
    colour = lib.stain_colour(args.cli)
    if colour is None:
        lib.fail("`scalestain stains` prints no display colour for H-DAB dab")

    # An unknown label: one line naming it and the labels there are.
    lib.fresh_dir(os.path.join(args.work, "unknown"))
    bad = lib.run_cli(args.cli, "convert", "--stain", "H-DAB", "--channel", "dab", "--quiet", "--out",
                      os.path.join(args.work, "unknown"), "--preview", "999x,0.5", src, expect_ok=False)
    lines = [line for line in bad.stderr.splitlines() if line.strip()]
    print(f"unknown label: exit {bad.returncode}: {bad.stderr.strip()}")
    fail.check(bad.returncode != 0, "an unknown sensitivity label exited 0")
    fail.check(len(lines) == 1 and "999x" in lines[0] and "available:" in lines[0],
               f"an unknown label gave {lines}, expected one line naming 999x and the available labels")
    if not lines or "available:" not in lines[-1]:
        fail.finish()
    labels = [s.strip() for s in lines[-1].split("available:", 1)[1].split(",")]
    label = labels[0]
    fail.check(not lib.dicom_files(os.path.join(args.work, "unknown")), "an unknown label still wrote files")

    sources = lib.source_levels([src])
    out = os.path.join(args.work, "blend-half")
    convert(args.cli, src, out, f"{label},0.5")
    pyramid = lib.derived_pyramids(out).get("sensitivity-" + label.replace(" ", "-"))
    preview = preview_levels(out, label)
    if not fail.check(pyramid is not None and preview is not None, f"no pyramid or preview for {label} under {out}"):
        fail.finish()
    sizes = [(int(lv[0].TotalPixelMatrixColumns), int(lv[0].TotalPixelMatrixRows)) for lv in pyramid]
    psizes = [(int(lv[0].TotalPixelMatrixColumns), int(lv[0].TotalPixelMatrixRows)) for lv in preview]
    fail.check(sizes == psizes, f"preview level sizes {psizes} differ from the pyramid's {sizes}")

    start_index = [i for i, lv in enumerate(sources)
                   if (int(lv[0].TotalPixelMatrixColumns), int(lv[0].TotalPixelMatrixRows)) == sizes[0]]
    if not fail.check(len(start_index) == 1, f"no single source level of size {sizes[0]}"):
        fail.finish()
    original = lib.assemble(sources[start_index[0]])[0]
    maps = [lib.assemble(lv)[0] for lv in pyramid]
    originals = [original]
    for _ in range(1, len(maps)):
        originals.append(meanpool2(originals[-1]))
    overview = 2 ** (len(maps) - 1)

    tile_rows, tile_columns = int(preview[0][0].Rows), int(preview[0][0].Columns)
    fail.check((tile_rows, tile_columns) == (int(pyramid[0][0].Rows), int(pyramid[0][0].Columns)),
               "preview tiles differ in size from the pyramid's")
    got_levels = [lib.assemble(lv)[0] for lv in preview] if psizes == sizes else []
    for k, got in enumerate(got_levels):
        factor = 0.5 * lib.zoom_fade(2 ** k, 1, overview)
        compare(fail, f"blend 0.5, level {k} (factor {factor:.3f})", got,
                lib.blend(originals[k], maps[k], colour, factor), tile_rows, tile_columns)
    # The check can fail: at the overview neither the plain original nor the blend without the zoom fade
    # at the level above it passes it.
    if fail.check(len(got_levels) >= 3, f"{len(got_levels)} preview levels; the test needs three"):
        wrong = [("the plain original", len(maps) - 1, originals[-1]),
                 ("blend 0.5 without the zoom fade", 1, lib.blend(originals[1], maps[1], colour, 0.5))]
        for what, k, pixels in wrong:
            ok, text = matches(got_levels[k], pixels, tile_rows, tile_columns)
            print(f"level {k} against {what} (must not match): {text}")
            fail.check(not ok, f"level {k} also matches {what}: the check proves nothing")

    # Metadata of the start level's instance and the references back to the source.
    first = preview[0][0]
    src_ds = sources[start_index[0]][0]
    fail.check(str(first.SOPClassUID) == lib.WSI_SOP_CLASS, f"preview SOP class {first.SOPClassUID}")
    fail.check(list(first.ImageType) == ["DERIVED", "PRIMARY", "VOLUME", "NONE"], f"Image Type {list(first.ImageType)}")
    fail.check(str(first.DimensionOrganizationType) == "TILED_FULL", f"{first.DimensionOrganizationType}")
    fail.check(str(first.file_meta.TransferSyntaxUID) == "1.2.840.10008.1.2.4.50",
               f"transfer syntax {first.file_meta.TransferSyntaxUID}, expected JPEG baseline")
    want_description = f"Scale Stain DAB preview, sensitivity {label}, blend 0.5"
    fail.check(str(first.SeriesDescription) == want_description,
               f"Series Description {first.SeriesDescription!r}, expected {want_description!r}")
    fail.check(str(first.StudyInstanceUID) == str(src_ds.StudyInstanceUID), "the preview left the source's study")
    derived = pyramid[0][0]
    for keyword in ("PatientID", "PatientName", "StudyID", "AccessionNumber", "ContainerIdentifier"):
        fail.check(str(first.get(keyword, "")) == str(derived.get(keyword, "")),
                   f"the preview's {keyword} {first.get(keyword)!r} is not the pyramid's {derived.get(keyword)!r}")
    fail.check(str(first.get("PatientID", "")) == str(src_ds.get("PatientID", "")),
               "the preview's Patient ID is not the source's")
    fail.check(str(first.FrameOfReferenceUID) == str(pyramid[0][0].FrameOfReferenceUID),
               "the preview's Frame of Reference is not the pyramid's")
    fail.check(str(first.SeriesInstanceUID) not in (str(src_ds.SeriesInstanceUID), str(pyramid[0][0].SeriesInstanceUID)),
               "the preview reuses a Series Instance UID")
    source_uids = {str(d.SOPInstanceUID) for d in sources[start_index[0]]}
    referenced = {str(i.ReferencedSOPInstanceUID) for i in first.get("SourceImageSequence", [])}
    fail.check(referenced == source_uids, f"Source Image Sequence {referenced}, expected {source_uids}")
    series_refs = {str(s.SeriesInstanceUID) for s in first.get("ReferencedSeriesSequence", [])}
    fail.check(str(src_ds.SeriesInstanceUID) in series_refs, f"Referenced Series Sequence {series_refs}")
    fail.check("blend" in str(first.get("DerivationDescription", "")), "no Derivation Description of the blend")

    for f in lib.dicom_files(os.path.dirname(preview[0][0].filename)):
        errors = lib.dciodvfy_errors(f)
        fail.check(not errors, f"dciodvfy {os.path.basename(f)}:\n  " + "\n  ".join(errors[:10]))
    print(f"dciodvfy: {len(lib.dicom_files(os.path.dirname(preview[0][0].filename)))} preview instances checked")

    # Blend 0: the original at every level.
    out0 = os.path.join(args.work, "blend-zero")
    convert(args.cli, src, out0, f"{label},0")
    zero = preview_levels(out0, label)
    if fail.check(zero is not None and len(zero) == len(originals), f"blend 0: preview levels {zero and len(zero)}"):
        for k, lv in enumerate(zero):
            compare(fail, f"blend 0, level {k}", lib.assemble(lv)[0], originals[k], tile_rows, tile_columns)

    # With the default settings (the pyramid without its start level) the preview is the same, byte for byte:
    # it always holds its start level, and blends the same maps.
    out_default = os.path.join(args.work, "blend-half-default")
    lib.convert(args.cli, [src], out_default, "--preview", f"{label},0.5", "--content-datetime", DATETIME)
    default = preview_levels(out_default, label)
    kept_files = sorted(lib.dicom_files(os.path.dirname(preview[0][0].filename)))
    default_files = sorted(lib.dicom_files(os.path.dirname(default[0][0].filename))) if default else []
    same = len(kept_files) == len(default_files) and all(
        os.path.basename(a) == os.path.basename(b) and open(a, "rb").read() == open(b, "rb").read()
        for a, b in zip(kept_files, default_files))
    fail.check(same, f"the preview differs without --keep-start-level: {len(default_files)} files vs {len(kept_files)}")
    fail.finish()


if __name__ == "__main__":
    main()
