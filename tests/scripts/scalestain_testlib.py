"""Shared helpers of the `scalestain convert` script tests: running the CLI, reading DICOM WSI levels with
pydicom (and pillow for JPEG / JPEG 2000 frames, OpenJPH's ojph_expand for HTJ2K ones), and the reference computations the product is checked
against (importance map, max-pool pyramid), written from the documented formulas, not from the product.

Every test imports this module from its own folder and runs under Debian's /usr/bin/python3 (numpy, pydicom,
pillow). Exit codes follow ctest: 0 pass, 1 fail, 77 skipped with a printed reason. A test skips only when an
optional input under ../shared is absent; a missing tool, module or command fails it, so that a test never
passes by not running. The end-to-end tests of the daemon (tests/integration/daemon_testlib.py) import the
generic helpers from here.
"""
import argparse
import glob
import io
import math
import os
import shutil
import subprocess
import sys

SKIP = 77
JPEG_TS_PREFIX = "1.2.840.10008.1.2.4.5"
JPEG_MAX_OFF_BY_2 = 0.005
PRIVATE_CREATOR = "SCALESTAIN 1.0"
WSI_SOP_CLASS = "1.2.840.10008.5.1.4.1.1.77.1.6"


def skip(reason):
    """Skips the test: only for an absent optional input under ../shared."""
    print(f"SKIP: {reason}")
    sys.exit(SKIP)


def fail(message):
    """Fails the test at once."""
    print(f"FAIL: {message}")
    sys.exit(1)


def parse_args():
    parser = argparse.ArgumentParser()
    parser.add_argument("--cli", required=True)
    parser.add_argument("--data", required=True)
    parser.add_argument("--shared", required=True)
    parser.add_argument("--work", required=True)
    args = parser.parse_args()
    if not os.path.exists(args.cli):
        fail(f"the CLI {args.cli} was not built")
    return args


def require_modules():
    """numpy, pydicom and pillow, or a failure naming what is missing."""
    try:
        import numpy  # noqa: F401
        import PIL.Image  # noqa: F401
        import pydicom  # noqa: F401
    except ImportError as e:
        fail(f"numpy, pydicom or pillow missing ({e}); install python3-pydicom and python3-pil")


def require_tool(name, package):
    """The path of the command-line tool `name`, or a failure naming its Debian package."""
    path = shutil.which(name)
    if path is None:
        fail(f"{name} not installed (Debian package {package}; deploy/install-deps.sh installs it)")
    return path


def fresh_dir(path):
    shutil.rmtree(path, ignore_errors=True)
    os.makedirs(path)
    return path


class Failures:
    """Collects failed checks so that one run reports all of them."""

    def __init__(self):
        self.items = []

    def check(self, ok, message):
        if not ok:
            self.items.append(message)
            print(f"FAIL: {message}")
        return ok

    def finish(self):
        if self.items:
            print(f"{len(self.items)} check(s) failed")
            sys.exit(1)
        print("all checks passed")
        sys.exit(0)


def run_cli(cli, *args, expect_ok=True):
    """Runs `scalestain ARGS`; with expect_ok a non-zero exit fails the test at once."""
    result = subprocess.run([cli, *args], capture_output=True, text=True)
    if expect_ok and result.returncode != 0:
        fail(f"{' '.join(result.args)} exited {result.returncode}:\n{result.stderr.strip()}")
    return result


def dciodvfy_errors(path, *options):
    """The lines of dciodvfy's report on a file (with `options`) that start with 'Error'."""
    dciodvfy = require_tool("dciodvfy", "dicom3tools")
    result = subprocess.run([dciodvfy, *options, path], capture_output=True, text=True, timeout=120)
    return [line for line in (result.stdout + result.stderr).splitlines() if line.startswith("Error")]


def require_command(cli, name):
    """Fails the test unless `scalestain --help` lists the command `name`."""
    out = run_cli(cli, "--help", expect_ok=False).stdout
    if not any(line.split()[:1] == [name] for line in out.splitlines()):
        fail(f"`scalestain --help` lists no {name} command")


def native_lossless_codecs(cli):
    """Lossless codecs pydicom decodes without plugins that this build's convert offers: uncompressed, and
    rle once `convert --help` lists it."""
    helptext = run_cli(cli, "convert", "--help").stdout
    return ["uncompressed"] + (["rle"] if "rle" in helptext else [])


def convert(cli, inputs, out, *extra, codec="uncompressed"):
    fresh_dir(out)
    return run_cli(cli, "convert", "--stain", "H-DAB", "--channel", "dab", "--codec", codec, "--quiet",
                   "--out", out, *extra, *inputs)


# --- reading DICOM WSI ---------------------------------------------------------------------------------

def frame_bytes(ds):
    """The encoded frames of an encapsulated instance, in stored order."""
    from pydicom.encaps import generate_pixel_data_frame
    return list(generate_pixel_data_frame(ds.PixelData, int(ds.get("NumberOfFrames", 1))))


HTJ2K_SYNTAXES = ("1.2.840.10008.1.2.4.201", "1.2.840.10008.1.2.4.202", "1.2.840.10008.1.2.4.203")


def decode_htj2k(codestream):
    """One HTJ2K codestream decoded by OpenJPH's ojph_expand (Debian's openjph-tools) to an array of uint8:
    (rows, columns) for one component, (rows, columns, 3) for three (the colour transform undone)."""
    import tempfile
    import numpy as np
    expand = require_tool("ojph_expand", "openjph-tools")
    with tempfile.TemporaryDirectory() as work:
        j2c = os.path.join(work, "frame.j2c")
        with open(j2c, "wb") as f:
            f.write(codestream)
        for suffix in (".pgm", ".ppm"):  # ojph_expand refuses the one that does not fit the components
            out = os.path.join(work, "frame" + suffix)
            if subprocess.run([expand, "-i", j2c, "-o", out], capture_output=True).returncode == 0:
                break
        else:
            fail("ojph_expand cannot decode an HTJ2K frame")
        with open(out, "rb") as f:
            data = f.read()
    magic, width, height, maxval = data.split(maxsplit=4)[:4]
    channels = 3 if magic == b"P6" else 1
    sample = np.dtype(">u2") if int(maxval) > 255 else np.dtype(np.uint8)
    pixels = np.frombuffer(data[-int(width) * int(height) * channels * sample.itemsize:], dtype=sample)
    return pixels.reshape((int(height), int(width), 3) if channels == 3 else (int(height), int(width)))


def decode_frames(ds):
    """All frames as an array (frames, rows, columns[, 3]) of uint8, RGB for colour images: native and RLE by
    pydicom, JPEG and JPEG 2000 by pillow, HTJ2K by OpenJPH's ojph_expand."""
    import numpy as np
    from PIL import Image
    syntax = str(ds.file_meta.TransferSyntaxUID)
    if syntax in HTJ2K_SYNTAXES:
        return np.stack([decode_htj2k(f).astype(np.uint8) for f in frame_bytes(ds)])
    jpeg_family = syntax.startswith("1.2.840.10008.1.2.4.5") or syntax in (
        "1.2.840.10008.1.2.4.90", "1.2.840.10008.1.2.4.91")
    if not jpeg_family:  # native or RLE: pydicom decodes these itself
        a = ds.pixel_array
        if int(ds.get("NumberOfFrames", 1)) == 1:
            a = a[None]
        if ds.SamplesPerPixel == 3 and ds.PhotometricInterpretation.startswith("YBR"):
            from pydicom.pixel_data_handlers.util import convert_color_space
            a = convert_color_space(a, ds.PhotometricInterpretation, "RGB", per_frame=True)
        return a.astype(np.uint8)
    frames = []
    for f in frame_bytes(ds):
        img = Image.open(io.BytesIO(f))
        img = img.convert("RGB" if ds.SamplesPerPixel == 3 else "L")
        frames.append(np.asarray(img))
    return np.stack(frames)


def frame_positions(ds):
    """(row, column) 0-based of each stored frame in the total pixel matrix: from the per-frame Plane
    Position (Slide) when present (TILED_SPARSE, or TILED_FULL files that list them anyway), else from the
    TILED_FULL order (row-major over tiles, after the concatenation's frame offset)."""
    per_frame = ds.get("PerFrameFunctionalGroupsSequence")
    n = int(ds.get("NumberOfFrames", 1))
    if per_frame is not None and len(per_frame) == n and "PlanePositionSlideSequence" in per_frame[0]:
        out = []
        for item in per_frame:
            p = item.PlanePositionSlideSequence[0]
            out.append((int(p.RowPositionInTotalImagePixelMatrix) - 1,
                        int(p.ColumnPositionInTotalImagePixelMatrix) - 1))
        return out
    across = -(-int(ds.TotalPixelMatrixColumns) // int(ds.Columns))
    offset = int(ds.get("ConcatenationFrameOffsetNumber", 0))
    return [((i // across) * int(ds.Rows), (i % across) * int(ds.Columns)) for i in range(offset, offset + n)]


def assemble(datasets):
    """The total pixel matrix of one level from its instances (several for a concatenation)."""
    import numpy as np
    first = datasets[0]
    h, w = int(first.TotalPixelMatrixRows), int(first.TotalPixelMatrixColumns)
    colour = int(first.SamplesPerPixel) == 3
    out = np.zeros((h, w, 3) if colour else (h, w), np.uint8)
    filled = np.zeros((h, w), bool)
    for ds in datasets:
        frames = decode_frames(ds)
        for frame, (r, c) in zip(frames, frame_positions(ds)):
            fh, fw = min(frame.shape[0], h - r), min(frame.shape[1], w - c)
            out[r:r + fh, c:c + fw] = frame[:fh, :fw]
            filled[r:r + fh, c:c + fw] = True
    return out, filled


_source_cache = {}


def _assembled_source(datasets):
    """assemble() of a source level, decoded once per test run (tests check it against several outputs)."""
    key = tuple(str(d.SOPInstanceUID) for d in datasets)
    if key not in _source_cache:
        _source_cache[key] = assemble(datasets)[0]
    return _source_cache[key]


def read_instances(paths):
    import pydicom
    return [pydicom.dcmread(p) for p in paths]


def dicom_files(folder):
    """The files under folder, recursively, but for unfinished ones (.part) and the JSON and TIFF files
    `scalestain synth` writes next to its DICOM."""
    return sorted(p for p in glob.glob(os.path.join(folder, "**", "*"), recursive=True)
                  if os.path.isfile(p) and not p.endswith((".json", ".tif", ".part")))


def group_levels(datasets):
    """Datasets grouped into levels (same total pixel matrix), largest first. Label, overview and thumbnail
    images are left out; an instance without Image Type value 3 counts as a level."""
    levels = {}
    for ds in datasets:
        image_type = list(ds.get("ImageType", []))
        if len(image_type) > 2 and image_type[2] in ("LABEL", "OVERVIEW", "THUMBNAIL"):
            continue
        key = (int(ds.TotalPixelMatrixColumns), int(ds.TotalPixelMatrixRows))
        levels.setdefault(key, []).append(ds)
    return [levels[k] for k in sorted(levels, key=lambda k: -k[0] * k[1])]


def derived_pyramids(out_root):
    """{folder name "sensitivity-<label>": [level datasets, largest first]} of every derived series under
    out_root (one source series), instances loaded with pixels."""
    result = {}
    for folder in sorted(glob.glob(os.path.join(out_root, "*", "sensitivity-*"))):
        result[os.path.basename(folder)] = group_levels(read_instances(dicom_files(folder)))
    return result


def source_levels(paths):
    """Level datasets of a source series (files or folders), largest first."""
    files = []
    for p in paths:
        files.extend(dicom_files(p) if os.path.isdir(p) else [p])
    import pydicom
    datasets = [pydicom.dcmread(f) for f in files]
    return group_levels([d for d in datasets if str(d.SOPClassUID) == WSI_SOP_CLASS])


# --- the private block ---------------------------------------------------------------------------------

def private_block(ds):
    """{element offset: value} of the SCALESTAIN 1.0 block in group 0099, found through its creator (the
    block number is not assumed); None without one."""
    for element in range(0x10, 0x100):
        tag = (0x0099 << 16) | element
        if tag in ds and str(ds[tag].value).strip() == PRIVATE_CREATOR:
            base = element << 8
            block = {}
            for off in range(0x01, 0x100):
                t = (0x0099 << 16) | base | off
                if t in ds:
                    block[off] = ds[t].value
            return block
    return None


def as_list(value):
    if isinstance(value, (list, tuple)) or type(value).__name__ == "MultiValue":
        return list(value)
    return [value]


def stain_preset_lines(cli, preset="H-DAB"):
    """The words of each channel line of a preset's block in `scalestain stains` (the block starts with the
    preset's name at the line start; its channel lines are indented)."""
    out, inside = [], False
    for line in run_cli(cli, "stains").stdout.splitlines():
        words = line.split()
        if not words:
            continue
        if not line.startswith(" "):
            inside = words[0] == preset
        elif inside:
            out.append(words)
    return out


def stain_preset_rows(cli, preset="H-DAB"):
    """The normalised OD rows of a preset as `scalestain stains` prints them: {channel name: (r, g, b)}.
    Lines look like 'name  od r g b'."""
    rows = {}
    for words in stain_preset_lines(cli, preset):
        if "od" in words:
            i = words.index("od")
            try:
                rows[words[0]] = tuple(float(x) for x in words[i + 1:i + 4])
            except ValueError:
                pass
    return rows


def stain_colour(cli, preset="H-DAB", channel="dab"):
    """The display colour `scalestain stains` prints for a channel: a line 'name od r g b  colour #rrggbb'."""
    for words in stain_preset_lines(cli, preset):
        if words[0].lower() == channel and "colour" in words:
            text = words[words.index("colour") + 1].lstrip("#")
            if len(text) == 6:
                return tuple(int(text[i:i + 2], 16) for i in (0, 2, 4))
    return None


# --- reference computations ----------------------------------------------------------------------------

def importance_levels(rgb, od_rows, channel, od_background, od_full):
    """pipeline/deconvolver.hpp's formula in float64 before rounding: od = -log10(max(I, 1) / 255),
    c = od . (column `channel` of the inverse of the OD row matrix), 255 (c - bg) / (full - bg) + 0.5."""
    import numpy as np
    m = np.asarray(od_rows, float).reshape(3, 3)
    column = np.linalg.inv(m)[:, channel]
    od = -np.log10(np.maximum(np.arange(256, dtype=float), 1.0) / 255.0)  # per 8-bit value: same numbers
    c = od[rgb[..., 0]] * column[0] + od[rgb[..., 1]] * column[1] + od[rgb[..., 2]] * column[2]
    return 255.0 * (c - od_background) / (od_full - od_background) + 0.5


def importance_map(rgb, od_rows, channel, od_background, od_full):
    """The ungated map: clamp(round(255 (c - bg) / (full - bg)))."""
    import numpy as np
    v = np.floor(importance_levels(rgb, od_rows, channel, od_background, od_full))
    return np.clip(v, 0, 255).astype(np.uint8)


def gate_masks(levels, size, strong, slack):
    """pipeline/importance_gate.hpp's median gate written with scipy: a pixel is kept when the median of its
    size x size neighbourhood of the map (0 beyond the image) is non-zero or its own value reaches `strong`.
    `levels` is importance_levels; returns (surely kept, possibly kept): the decision with every value `slack`
    grey levels lower and higher, since decoders and tables round a grey level differently."""
    import numpy as np
    from scipy import ndimage

    def kept(shift):
        v = np.clip(np.floor(levels + shift), 0, 255).astype(np.uint8)
        median = ndimage.median_filter(v, size=size, mode="constant", cval=0)
        return (median > 0) | (v >= strong)
    return kept(-slack), kept(slack)


def maxpool2(a):
    """One max-value 2x2 subsampling step: ceil size, an odd edge takes the max of the pixels that exist."""
    import numpy as np
    h, w = a.shape
    padded = np.zeros((h + h % 2, w + w % 2), a.dtype)  # 0 never wins a max of uint8
    padded[:h, :w] = a
    return padded.reshape(padded.shape[0] // 2, 2, padded.shape[1] // 2, 2).max(axis=(1, 3))


def check_derived_pyramid(fail, name, levels, sources):
    """The pixel checks of one derived pyramid (levels as derived_pyramids gives them) against the source
    levels (source_levels). The reference start level is importance_map of the source level the private
    block names; the series' first level is that map (--keep-start-level) or, by default, its maxpool2, within
    +-1 (for a JPEG source at most JPEG_MAX_OFF_BY_2 of the pixels off by 2, as libjpeg builds may decode
    slightly differently); each next level = maxpool2 of the previous one exactly, the last level the first
    that fits in one tile, every pixel covered by a frame. Returns the start level's map when the series holds
    it, else None (also on failure)."""
    import numpy as np
    start = levels[0][0]
    block = private_block(start)
    if not fail.check(block is not None, f"{name}: no {PRIVATE_CREATOR} private block"):
        return None
    source_index = int(block[0x07])
    if not fail.check(0 <= source_index < len(sources),
                      f"{name}: private block start level {source_index}, the source has {len(sources)} levels"):
        return None
    first_size = (int(start.TotalPixelMatrixColumns), int(start.TotalPixelMatrixRows))
    source_size = (int(sources[source_index][0].TotalPixelMatrixColumns),
                   int(sources[source_index][0].TotalPixelMatrixRows))
    half = tuple((v + 1) // 2 for v in source_size)
    if not fail.check(first_size in (source_size, half),
                      f"{name}: first level {first_size}, start level {source_index} is {source_size}"):
        return None
    holds_start = first_size == source_size
    maps = []
    for lv in levels:
        pixels, filled = assemble(lv)
        fail.check(bool(filled.all()), f"{name}: level {pixels.shape} has pixels no frame covers")
        maps.append(pixels)

    rgb = _assembled_source(sources[source_index])
    args = (rgb, as_list(block[0x03]), int(block[0x04]), float(block[0x05]), float(block[0x06]))
    expected = importance_map(*args)
    fail.check(bool(expected.max() > 0), f"{name}: the reference map is all zero, the check proves nothing")
    gated = block.get(0x0C) == "median"
    lower = expected
    if gated:
        # The gate's decision, with every value 2 grey levels lower (surely kept) and higher (possibly kept):
        # where a grey level of rounding decides, the map may hold the pixel or 0.
        strong = int(np.floor(255.0 * (float(block[0x0E]) - args[3]) / (args[4] - args[3]) + 0.5))
        sure, maybe = gate_masks(importance_levels(*args), int(block[0x0D]), strong, 2)
        print(f"{name}: median gate {int(block[0x0D])}, {100 * np.mean(sure):.1f} % surely kept, "
              f"{100 * np.mean(maybe & ~sure):.2f} % undecided")
        lower = np.where(sure, expected, 0).astype(np.uint8)
        expected = np.where(maybe, expected, 0).astype(np.uint8)
    if not holds_start:
        # max over 2x2 keeps the +-1 and +-2 bounds of the start level
        expected, lower = maxpool2(expected), maxpool2(lower)
    if not fail.check(expected.shape == maps[0].shape, f"{name}: first level {maps[0].shape} vs {expected.shape}"):
        return None
    got = maps[0].astype(int)
    # The distance from the map to [lower, expected] (one value without a gate).
    diff = np.maximum(lower.astype(int) - got, 0) + np.maximum(got - expected.astype(int), 0)
    jpeg = str(sources[source_index][0].file_meta.TransferSyntaxUID).startswith(JPEG_TS_PREFIX)
    off2 = float(np.mean(diff == 2))
    print(f"{name}: {'start level' if holds_start else 'start level left out, first level'} "
          f"{maps[0].shape[1]}x{maps[0].shape[0]}, max |diff| {diff.max()}, "
          f"off by 1 {100 * np.mean(diff == 1):.3f} %, off by 2 {100 * off2:.4f} %, nonzero "
          f"{100 * np.mean(maps[0] > 0):.1f} %, {len(maps)} levels")
    if jpeg:
        fail.check(diff.max() <= 2 and off2 <= JPEG_MAX_OFF_BY_2,
                   f"{name}: first level vs numpy (JPEG source): max diff {diff.max()}, {100 * off2:.3f} % off by 2")
    else:
        fail.check(diff.max() <= 1, f"{name}: first level vs numpy: max diff {diff.max()}")

    for k in range(1, len(maps)):
        want = maxpool2(maps[k - 1])
        ok = want.shape == maps[k].shape and bool(np.array_equal(want, maps[k]))
        fail.check(ok, f"{name}: level {k} {maps[k].shape} is not max-pool 2x2 of level {k - 1} {want.shape}")
    tile_w, tile_h = int(start.Columns), int(start.Rows)
    fits = [m.shape[0] <= tile_h and m.shape[1] <= tile_w for m in maps]
    fail.check(fits[-1] and not any(fits[:-1]),
               f"{name}: levels {[m.shape for m in maps]} do not stop at the first fitting one {tile_w}x{tile_h} tile")
    return maps[0] if holds_start else None

# --- the fidelity measures of the importance map (tests/scripts/test_importance_gate.py) -------------------
# Objects are the connected regions of the 5x5 median of a reference DAB OD at >= OBJECT_OD with >=
# MIN_OBJECT_PX px; faint when their mean OD is below STRONG_OD; kept when at least half their pixels are
# non-zero in the map. The far field is every pixel more than FAR_PX from any object; the overview is the
# 1/OVERVIEW level (block maxima: what max-subsampling gives).

OBJECT_OD = 0.10
STRONG_OD = 0.22
MIN_OBJECT_PX = 80
FAR_PX = 8
OVERVIEW = 16
# The targets every input must meet (tests/scripts/test_importance_gate.py, test_stain_estimation.py).
MIN_FAINT_KEPT, MIN_STRONG_KEPT, MAX_FAR, MAX_OVERVIEW_RATIO = 0.80, 0.95, 0.01, 2.0

def reference_od(rgb):
    import skimage.color
    return 6.0 * skimage.color.rgb2hed(rgb)[..., 2]


def objects_of(od):
    import numpy as np
    from scipy import ndimage
    labels, n = ndimage.label(ndimage.median_filter(od, size=5) >= OBJECT_OD)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    keep = np.nonzero(sizes >= MIN_OBJECT_PX)[0]
    keep = keep[keep > 0]
    means = ndimage.mean(od, labels, keep)
    return labels, keep, np.asarray(means)


def block_max(a, block):
    import numpy as np
    h, w = -(-a.shape[0] // block) * block, -(-a.shape[1] // block) * block
    padded = np.zeros((h, w), a.dtype)
    padded[:a.shape[0], :a.shape[1]] = a
    return padded.reshape(h // block, block, w // block, block).max(axis=(1, 3))


def measure(name, importance, od):
    """The four measures of `importance` (uint8 map) against the reference OD."""
    import numpy as np
    from scipy import ndimage
    labels, ids, means = objects_of(od)
    nonzero = importance > 0
    kept_share = ndimage.mean(nonzero, labels, ids) if len(ids) else np.zeros(0)
    kept = np.asarray(kept_share) >= 0.5
    faint, strong = means < STRONG_OD, means >= STRONG_OD
    in_objects = np.isin(labels, ids)
    far = ndimage.distance_transform_edt(~in_objects) > FAR_PX
    m = {
        "faint": int(faint.sum()), "faint_kept": int((kept & faint).sum()),
        "strong": int(strong.sum()), "strong_kept": int((kept & strong).sum()),
        "far": float(nonzero[far].mean()),
        "overview": float((block_max(importance, OVERVIEW) > 0).mean()),
        "objects_overview": float(block_max(in_objects.astype(np.uint8), OVERVIEW).mean()),
    }
    m["faint_share"] = m["faint_kept"] / max(m["faint"], 1)
    m["strong_share"] = m["strong_kept"] / max(m["strong"], 1)
    print(f"{name}: faint {m['faint_kept']}/{m['faint']}, strong {m['strong_kept']}/{m['strong']}, far field "
          f"{100 * m['far']:.2f} % non-zero, 1/{OVERVIEW} overview {100 * m['overview']:.1f} % non-zero "
          f"(objects {100 * m['objects_overview']:.1f} %, {m['overview'] / max(m['objects_overview'], 1e-9):.2f}x)")
    return m


BLEND_STEPS = 1000  # pipeline/blend.hpp kBlendSteps


def zoom_fade(level, start, overview):
    if level <= start:
        return 0.0
    if level >= overview:
        return 1.0
    return math.log(level / start) / math.log(overview / start)


def blend(original, importance, colour, factor):
    """pipeline/blend.hpp: alpha' = (importance/255) min(1, 2f), background = lerp(original, white,
    max(0, 2f - 1)), out = background (1 - alpha') + colour alpha', f quantised to 1/(2 kBlendSteps),
    integer arithmetic with round half up."""
    import numpy as np
    n = BLEND_STEPS
    steps = int(math.floor(factor * 2 * n + 0.5))
    t, u = min(steps, n), max(steps - n, 0)
    o = original.astype(np.int64)
    imp = importance.astype(np.int64)[..., None]
    c = np.asarray(colour, np.int64)
    background = o * n + (255 - o) * u
    alpha = imp * t
    numerator = background * (255 * n - alpha) + c * n * alpha
    d = 255 * n * n
    return ((numerator + d // 2) // d).astype(np.uint8)


def ki67_scan_dicom(fail, args):
    """The Ki-67 scan tests/data/ihc/qupath_OS-2-ndpi.ome.tif made a DICOM pyramid by Debian's
    OrthancWSIDicomizer, in WORK/ki67; returns the folder (fails the test when the scan or the tool is
    missing or the conversion fails)."""
    import subprocess
    dicomizer = require_tool("OrthancWSIDicomizer", "orthanc-wsi")
    tif = os.path.join(args.data, "ihc", "qupath_OS-2-ndpi.ome.tif")
    if not fail.check(os.path.exists(tif), f"the Ki-67 scan {tif} is absent"):
        fail.finish()
    folder = fresh_dir(os.path.join(args.work, "ki67"))
    made = subprocess.run([dicomizer, "--folder", folder, "--pyramid", "1", "--threads", "2", tif],
                          capture_output=True, text=True)
    if not fail.check(made.returncode == 0, f"OrthancWSIDicomizer exited {made.returncode}: {made.stderr[-300:]}"):
        fail.finish()
    return folder
