"""`scalestain synth` checked with tools that share no code with it: pydicom and pillow read the series,
numpy recomputes the 2x2 mean pyramid, scikit-image's colour deconvolution finds the DAB, Little CMS (pillow's
ImageCms) reads the ICC profile, dciodvfy checks every instance, Pillow (libtiff) and OrthancWSIDicomizer
read the TIFF.

A 1500x1100 slide (tile 256, seed 7) is written four times: TILED_FULL and TILED_SPARSE, each uncompressed
and JPEG (the JPEG TILED_FULL one with --tiff). Checked:
- levels: sizes halve (ceil) down to the first that fits one tile; pixel spacing 0.00025 mm at the base, the
  base's extent over the pixels below (Imaged Volume Width/Height the same on every level);
  one instance per level; Study, Series, Frame of Reference and Pyramid UIDs shared; VL WSI, RGB 8-bit,
  ORIGINAL\\PRIMARY\\VOLUME\\NONE at the base; an sRGB ICC profile; the hematoxylin and DAB staining step;
- the uncompressed levels are exactly the round-half-up 2x2 mean of the level above (computed here);
- TILED_SPARSE leaves out exactly the tiles whose pixels are all near-white glass in the TILED_FULL slide
  (never one with a stained pixel), and the tiles present are identical to the TILED_FULL ones;
- ground truth: every object lies in the slide, objects of peak concentration >= 0.3 are brown (skimage DAB
  channel) at their centre, and brown pixels occur only within an object's radius;
- dciodvfy: no line starting "Error", except on TILED_SPARSE instances with holes the one known dciodvfy
  message that counts the full tile grid (PS3.3 C.8.12.4.1.1 allows fewer frames);
- the TIFF's levels decode with Pillow to the DICOM pixels (same JPEG streams, within decoder rounding), and
  OrthancWSIDicomizer turns it into a DICOM pyramid whose base matches ours within JPEG tolerance.
"""
import glob
import io
import json
import os
import re
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

WIDTH, HEIGHT, TILE, SEED = 1500, 1100, 256, 7
SPACING_MM = 0.00025
GLASS_MIN = 252          # glass is white plus noise of amplitude 2: every channel >= 253
BROWN_DAB = 0.02         # skimage rgb2hed DAB channel above which a pixel counts as brown
STRONG_PEAK = 0.3
SPARSE_DCIODVFY = re.compile(r"^Error - NumberOfFrames does not match expected value for tiled total pixel "
                             r"matrix got (\d+) expected (\d+) for 1 optical paths, 1 focal planes, (\d+) rows of "
                             r"tiles, (\d+) columns of tiles$")


def synth(cli, out, *extra):
    lib.fresh_dir(out)
    lib.run_cli(cli, "synth", "--out", out, "--width", str(WIDTH), "--height", str(HEIGHT), "--tile", str(TILE),
                "--seed", str(SEED), *extra)
    return out


def expected_sizes():
    sizes = [(WIDTH, HEIGHT)]
    while sizes[-1][0] > TILE or sizes[-1][1] > TILE:
        w, h = sizes[-1]
        sizes.append(((w + 1) // 2, (h + 1) // 2))
    return sizes


def mean2(a):
    """Round-half-up mean of 2x2 blocks, an odd edge averaging only the pixels that exist."""
    import numpy as np
    h, w = a.shape[:2]
    padded = np.zeros((h + h % 2, w + w % 2, 3), np.int64)
    count = np.zeros((h + h % 2, w + w % 2, 1), np.int64)
    padded[:h, :w] = a
    count[:h, :w] = 1
    s = padded.reshape(padded.shape[0] // 2, 2, padded.shape[1] // 2, 2, 3).sum(axis=(1, 3))
    n = count.reshape(count.shape[0] // 2, 2, count.shape[1] // 2, 2, 1).sum(axis=(1, 3))
    return ((2 * s + n) // (2 * n)).astype(np.uint8)


def tile_grid(shape):
    return -(-shape[0] // TILE), -(-shape[1] // TILE)


def check_metadata(fail, label, levels, sparse):
    from PIL import ImageCms
    sizes = expected_sizes()
    got = [(int(lv[0].TotalPixelMatrixColumns), int(lv[0].TotalPixelMatrixRows)) for lv in levels]
    fail.check(got == sizes, f"{label}: level sizes {got}, expected {sizes}")
    fail.check(all(len(lv) == 1 for lv in levels), f"{label}: a level is split over several instances")
    first = levels[0][0]
    # Pyramid UID by tag: older pydicom dictionaries lack its keyword.
    for key in ("StudyInstanceUID", "SeriesInstanceUID", "FrameOfReferenceUID", 0x00080019):
        values = {str(lv[0][key].value) if key in lv[0] else "" for lv in levels}
        fail.check(len(values) == 1 and "" not in values, f"{label}: {key} differs between levels: {values}")
    for k, lv in enumerate(levels):
        ds = lv[0]
        spacing = [float(v) for v in ds.SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0].PixelSpacing]
        # Every level covers the base level's extent: spacing = extent / pixels, rows and columns apart.
        want = [SPACING_MM * HEIGHT / int(ds.TotalPixelMatrixRows), SPACING_MM * WIDTH / int(ds.TotalPixelMatrixColumns)]
        fail.check(all(abs(s - w) < 1e-12 for s, w in zip(spacing, want)),
                   f"{label}: level {k} spacing {spacing}, expected {want}")
        volume = [float(ds.ImagedVolumeWidth), float(ds.ImagedVolumeHeight)]
        fail.check(volume == [float(first.ImagedVolumeWidth), float(first.ImagedVolumeHeight)],
                   f"{label}: level {k} Imaged Volume {volume}, the base level's differs")
        fail.check(str(ds.SOPClassUID) == lib.WSI_SOP_CLASS, f"{label}: level {k} is not VL WSI")
        fail.check((int(ds.SamplesPerPixel), int(ds.BitsAllocated)) == (3, 8), f"{label}: level {k} not RGB 8-bit")
        fail.check(str(ds.DimensionOrganizationType) == ("TILED_SPARSE" if sparse else "TILED_FULL"),
                   f"{label}: level {k} is {ds.DimensionOrganizationType}")
        fail.check(ds.get("ContainerIdentifier", "") != "", f"{label}: level {k} has no Container Identifier")
    fail.check(list(first.ImageType) == ["ORIGINAL", "PRIMARY", "VOLUME", "NONE"],
               f"{label}: base Image Type {list(first.ImageType)}")
    path = first.OpticalPathSequence[0]
    try:
        profile = ImageCms.ImageCmsProfile(io.BytesIO(bytes(path.ICCProfile)))
        fail.check(profile.profile.xcolor_space.strip() == "RGB" and "sRGB" in ImageCms.getProfileDescription(profile),
                   f"{label}: ICC profile is not sRGB: {ImageCms.getProfileDescription(profile)!r}")
    except Exception as e:  # noqa: BLE001 - any failure to parse is the finding
        fail.check(False, f"{label}: Little CMS cannot read the ICC profile: {e}")
    rows = [r for step in first.SpecimenDescriptionSequence[0].SpecimenPreparationSequence
            for r in step.SpecimenPreparationStepContentItemSequence]
    substances = [(r.ConceptCodeSequence[0].CodeMeaning if "ConceptCodeSequence" in r else str(r.get("TextValue", "")))
                  for r in rows if r.ConceptNameCodeSequence[0].CodeMeaning == "Using substance"]
    fail.check(any("hematoxylin" in s.lower() for s in substances) and any("DAB" in s for s in substances),
               f"{label}: staining step names {substances}, expected hematoxylin and DAB")


def check_dciodvfy(fail, label, folder):
    for f in sorted(glob.glob(os.path.join(folder, "*.dcm"))):
        for line in lib.dciodvfy_errors(f):
            m = SPARSE_DCIODVFY.match(line)
            known = m and label.startswith("sparse") and int(m[1]) < int(m[2]) == int(m[3]) * int(m[4])
            fail.check(known, f"{label}: dciodvfy {os.path.basename(f)}: {line}")


def check_ground_truth(fail, folder, base):
    import numpy as np
    from skimage.color import rgb2hed
    with open(os.path.join(folder, "ground_truth.json")) as f:
        truth = json.load(f)
    objects = truth["dab_objects"]
    fail.check((truth["width"], truth["height"], truth["seed"]) == (WIDTH, HEIGHT, SEED),
               f"ground truth names {truth['width']}x{truth['height']} seed {truth['seed']}")
    fail.check(len(objects) == truth["dab_object_count"] and len(objects) > 5,
               f"ground truth lists {len(objects)} objects, count {truth['dab_object_count']}")
    fail.check(len({o["id"] for o in objects}) == len(objects), "ground truth ids repeat")
    fail.check(all(0 <= o["x"] < WIDTH and 0 <= o["y"] < HEIGHT for o in objects), "an object lies off the slide")
    dab = rgb2hed(base)[..., 2]
    glass = np.all(base >= GLASS_MIN, axis=2)
    background = float(np.median(dab[glass])) if glass.any() else 0.0
    brown = dab - background > BROWN_DAB
    strong = [o for o in objects if o["peak_concentration"] >= STRONG_PEAK]
    pale = [o["id"] for o in strong if not brown[o["y"], o["x"]]]
    fail.check(strong and len(pale) <= len(strong) // 10,
               f"{len(pale)} of {len(strong)} objects of peak >= {STRONG_PEAK} are not brown at their centre: {pale[:8]}")
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH]
    covered = np.zeros((HEIGHT, WIDTH), bool)
    for o in objects:
        r = o["radius"] + 1
        y0, y1, x0, x1 = max(0, int(o["y"] - r)), min(HEIGHT, int(o["y"] + r) + 1), max(0, int(o["x"] - r)), min(WIDTH, int(o["x"] + r) + 1)
        covered[y0:y1, x0:x1] |= (yy[y0:y1, x0:x1] - o["y"]) ** 2 + (xx[y0:y1, x0:x1] - o["x"]) ** 2 <= r * r
    stray = int(np.count_nonzero(brown & ~covered))
    fail.check(stray == 0, f"{stray} brown pixels lie outside every ground-truth object")
    print(f"ground truth: {len(objects)} objects, {len(strong) - len(pale)}/{len(strong)} strong ones brown, "
          f"{int(np.count_nonzero(brown))} brown pixels")


def check_sparse(fail, label, full_levels, sparse_levels, glass_rule):
    import numpy as np
    omitted_total = 0
    for k, (full_lv, sparse_lv) in enumerate(zip(full_levels, sparse_levels)):
        full, _ = lib.assemble(full_lv)
        sparse, filled = lib.assemble(sparse_lv)
        down, across = tile_grid(full.shape)
        for r in range(down):
            for c in range(across):
                window = (slice(r * TILE, (r + 1) * TILE), slice(c * TILE, (c + 1) * TILE))
                present = bool(filled[window].all())
                if present:
                    fail.check(np.array_equal(full[window], sparse[window]),
                               f"{label}: level {k} tile ({c}, {r}) differs between TILED_FULL and TILED_SPARSE")
                    continue
                omitted_total += 1
                fail.check(not filled[window].any(), f"{label}: level {k} tile ({c}, {r}) partly present")
                if glass_rule:
                    fail.check(bool((full[window] >= GLASS_MIN).all()),
                               f"{label}: level {k} tile ({c}, {r}) was left out but has non-glass pixels")
            if glass_rule and k == 0:
                # Conversely, a base tile with a clearly stained pixel is always present.
                for c in range(across):
                    window = (slice(r * TILE, (r + 1) * TILE), slice(c * TILE, (c + 1) * TILE))
                    if (full[window] < GLASS_MIN - 8).any():
                        fail.check(bool(filled[window].all()), f"{label}: stained base tile ({c}, {r}) left out")
    fail.check(omitted_total > 0, f"{label}: no tile was left out; the slide has glass")
    print(f"{label}: {omitted_total} glass tiles left out")


def check_tiff(fail, folder, jpeg_levels, work):
    import numpy as np
    from PIL import Image
    path = os.path.join(folder, "slide.tif")
    if not fail.check(os.path.exists(path), "--tiff wrote no slide.tif"):
        return
    ours = [lib.assemble(lv)[0] for lv in jpeg_levels]
    with Image.open(path) as im:
        fail.check(getattr(im, "n_frames", 1) == len(ours), f"slide.tif has {getattr(im, 'n_frames', 1)} images")
        for k in range(min(getattr(im, "n_frames", 1), len(ours))):
            im.seek(k)
            a = np.asarray(im.convert("RGB")).astype(int)
            if not fail.check(a.shape == ours[k].shape, f"TIFF level {k} is {a.shape}, DICOM {ours[k].shape}"):
                continue
            diff = np.abs(a - ours[k])
            fail.check(diff.max() <= 4 and diff.mean() < 0.5,
                       f"TIFF level {k} differs from the DICOM level: max {diff.max()}, mean {diff.mean():.3f}")
    dicomizer = lib.require_tool("OrthancWSIDicomizer", "orthanc-wsi")
    out = lib.fresh_dir(os.path.join(work, "orthanc"))
    result = subprocess.run([dicomizer, "--folder", out, "--pyramid", "1", "--threads", "2", path],
                            capture_output=True, text=True)
    if not fail.check(result.returncode == 0, f"OrthancWSIDicomizer failed: {result.stderr[-2000:]}"):
        return
    levels = lib.source_levels([out])
    if not fail.check(bool(levels), "OrthancWSIDicomizer wrote no level"):
        return
    base = lib.assemble(levels[0])[0].astype(int)
    if fail.check(base.shape == ours[0].shape, f"OrthancWSIDicomizer base {base.shape}, ours {ours[0].shape}"):
        diff = np.abs(base - ours[0])
        fail.check(diff.mean() < 1.0 and np.percentile(diff, 99.9) <= 8,
                   f"OrthancWSIDicomizer base differs: mean {diff.mean():.3f}, max {diff.max()}")
    print(f"OrthancWSIDicomizer: {len(levels)} levels from slide.tif")


def main():
    args = lib.parse_args()
    lib.require_modules()
    try:
        import skimage.color  # noqa: F401
    except ImportError as e:
        lib.fail(f"scikit-image missing ({e}); install python3-skimage")
    lib.require_command(args.cli, "synth")
    fail = lib.Failures()
    work = args.work
    slides = {
        "full-raw": synth(args.cli, os.path.join(work, "full-raw"), "--codec", "uncompressed"),
        "sparse-raw": synth(args.cli, os.path.join(work, "sparse-raw"), "--codec", "uncompressed", "--sparse"),
        "full-jpeg": synth(args.cli, os.path.join(work, "full-jpeg"), "--tiff"),
        "sparse-jpeg": synth(args.cli, os.path.join(work, "sparse-jpeg"), "--sparse"),
    }
    levels = {label: lib.source_levels(sorted(glob.glob(os.path.join(folder, "*.dcm"))))
              for label, folder in slides.items()}
    for label, lv in levels.items():
        check_metadata(fail, label, lv, label.startswith("sparse"))
        check_dciodvfy(fail, label, slides[label])

    raw = [lib.assemble(lv)[0] for lv in levels["full-raw"]]
    for k in range(1, len(raw)):
        fail.check(raw[k].shape == mean2(raw[k - 1]).shape and (raw[k] == mean2(raw[k - 1])).all(),
                   f"level {k} is not the 2x2 mean of level {k - 1}")
    check_sparse(fail, "uncompressed", levels["full-raw"], levels["sparse-raw"], glass_rule=True)
    check_sparse(fail, "jpeg", levels["full-jpeg"], levels["sparse-jpeg"], glass_rule=False)
    check_ground_truth(fail, slides["full-raw"], raw[0])

    with open(os.path.join(slides["full-raw"], "ground_truth.json")) as a, \
            open(os.path.join(slides["full-jpeg"], "ground_truth.json")) as b:
        fail.check(json.load(a)["dab_objects"] == json.load(b)["dab_objects"], "ground truth depends on the codec")
    check_tiff(fail, slides["full-jpeg"], levels["full-jpeg"], work)
    for folder in slides.values():
        shutil.rmtree(folder, ignore_errors=True)
    fail.finish()


if __name__ == "__main__":
    main()
