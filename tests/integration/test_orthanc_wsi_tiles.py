"""Derived Scale Stain series served by the Orthanc whole-slide imaging plugin (Debian's orthanc-wsi), the
viewer behind Orthanc's own slide view.

A synthetic H-DAB slide (`scalestain synth`) is converted (`scalestain convert --stain H-DAB --channel dab`,
with --codec CODEC when given, else the CLI's default codec); the source and derived instances are uploaded
to Orthanc (POST /instances). For every derived series, GET /wsi/pyramids/{series} must describe one level
per derived instance (sizes and tile sizes of the DICOM headers), and for every level every tile
GET /wsi/tiles/{series}/{level}/{x}/{y} must answer 200 with an image that decodes (Pillow) to exactly the
pixels pydicom decodes from that level's frame (the tile's part inside the total pixel matrix; grey, or RGB
with three equal channels). A codec the plugin cannot decode shows up as a non-200 answer or as other pixels.

Run: /usr/bin/python3 tests/integration/test_orthanc_wsi_tiles.py --cli BUILD/scalestain --work DIR
     [--codec j2k|rle|jpegls|uncompressed|jpeg]
Skipped when Orthanc or the orthanc-wsi / orthanc-dicomweb plugins are not installed.
"""
import io
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402
import orthanc_viewer_testlib as vlib  # noqa: E402

WIDTH, HEIGHT, SEED = 1500, 1000, 11
LOSSY = ("1.2.840.10008.1.2.4.50", "1.2.840.10008.1.2.4.91", "1.2.840.10008.1.2.4.81")
LOSSY_TOLERANCE = 3   # a lossy codec's pixels decoded by two decoders may differ by rounding


def decode_tile(data):
    import numpy as np
    from PIL import Image
    image = Image.open(io.BytesIO(data))
    image.load()
    pixels = np.asarray(image)
    if pixels.ndim == 3:
        if pixels.shape[2] == 4:
            pixels = pixels[:, :, :3]
        if not (np.array_equal(pixels[:, :, 0], pixels[:, :, 1]) and np.array_equal(pixels[:, :, 0], pixels[:, :, 2])):
            return None, image.format, image.mode
        pixels = pixels[:, :, 0]
    return pixels, image.format, image.mode


def check_series(orthanc, series, problems, work):
    import numpy as np
    from PIL import UnidentifiedImageError
    name = os.path.basename(series["folder"])
    sid = orthanc.series_id(series["uid"])
    pyramid = orthanc.request("GET", f"/wsi/pyramids/{sid}", quiet=True)
    if not isinstance(pyramid, dict):
        problems.append(f"{name}: GET /wsi/pyramids/{sid} failed (the plugin does not accept the series)")
        return 0
    sizes = [tuple(s) for s in pyramid.get("Sizes", [])]
    expected = [(int(ds.TotalPixelMatrixColumns), int(ds.TotalPixelMatrixRows)) for ds in series["levels"]]
    if sizes != expected:
        problems.append(f"{name}: the plugin's level sizes {sizes}, the derived instances' {expected}")
        return 0
    tiles_checked = 0
    for level, (ds_header, path) in enumerate(zip(series["levels"], series["files"])):
        syntax = str(lib.read(path, pixels=False).file_meta.TransferSyntaxUID)
        tolerance = LOSSY_TOLERANCE if syntax in LOSSY else 0
        try:
            ds = vlib.read_decodable(path, work)
            matrix, _ = vlib.total_pixel_matrix(ds)
        except Exception as e:  # noqa: BLE001 - pydicom's own failure is a finding about the file
            problems.append(f"{name} level {level}: pydicom cannot decode {path} ({syntax}): {e}")
            continue
        if level == 0 and int(matrix.max()) < 128:
            problems.append(f"{name} level 0: the map's brightest pixel is {int(matrix.max())}: no stain to compare")
        rows, cols = int(ds.Rows), int(ds.Columns)
        tile_size = tuple(pyramid["TilesSizes"][level])
        if tile_size != (cols, rows):
            problems.append(f"{name} level {level}: plugin tile size {tile_size}, instance {cols}x{rows}")
            continue
        across, down = pyramid["TilesCount"][level]
        level_bad = []
        for y in range(down):
            for x in range(across):
                url = f"/wsi/tiles/{sid}/{level}/{x}/{y}"
                data = orthanc.request("GET", url, quiet=True, timeout=60)
                if data is None:
                    level_bad.append(f"GET {url} did not answer 200")
                    continue
                try:
                    tile, fmt, mode = decode_tile(data)
                except (UnidentifiedImageError, OSError) as e:
                    level_bad.append(f"GET {url}: not an image ({e}; {len(data)} bytes)")
                    continue
                if tile is None:
                    level_bad.append(f"GET {url}: {fmt} {mode} tile with unequal colour channels")
                    continue
                want = matrix[y * rows:(y + 1) * rows, x * cols:(x + 1) * cols]
                got = tile[:want.shape[0], :want.shape[1]]
                if got.shape != want.shape:
                    level_bad.append(f"GET {url}: tile {tile.shape}, expected at least {want.shape}")
                    continue
                diff = np.abs(got.astype(np.int16) - want.astype(np.int16))
                if diff.max() > tolerance:
                    level_bad.append(f"GET {url}: {fmt} {mode} tile differs from the DICOM frame in "
                                     f"{int((diff > tolerance).sum())} of {diff.size} pixels (max {int(diff.max())}; "
                                     f"tile mean {got.mean():.1f}, frame mean {want.mean():.1f})")
                    continue
                tiles_checked += 1
        if level_bad:
            problems.append(f"{name} level {level} ({syntax}): {len(level_bad)} of {across * down} tiles wrong, "
                            f"first: {level_bad[0]}")
        else:
            print(f"  {name} level {level}: {across}x{down} tiles of {cols}x{rows} equal the DICOM pixels ({syntax})")
    return tiles_checked


def body(args, procs):
    plugins = vlib.require_orthanc("wsi", "dicomweb")
    work = lib.fresh_dir(args.work)
    started = time.monotonic()
    slide = vlib.Slide(args.cli, work, args.codec, WIDTH, HEIGHT, SEED)
    orthanc = vlib.PluginOrthanc(procs, work, plugins)
    orthanc.upload(slide.all_files())
    print(f"uploaded {len(slide.all_files())} instances to Orthanc in {time.monotonic() - started:.1f} s "
          f"(codec {args.codec or 'CLI default'})")
    problems, checked = [], 0
    for series in slide.derived:
        checked += check_series(orthanc, series, problems, work)
    if problems:
        lib.fail(f"codec {args.codec or 'CLI default'}: the WSI plugin does not serve the derived pixels:\n  "
                 + "\n  ".join(problems))
    print(f"{checked} tiles of {len(slide.derived)} derived series served by the WSI plugin equal pydicom's pixels")


if __name__ == "__main__":
    lib.run_test(body, vlib.parse_args())
