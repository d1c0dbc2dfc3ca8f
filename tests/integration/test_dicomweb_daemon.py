"""scalestaind's DICOMweb (/dicom-web) end to end, against pydicom's reading of the stored files.

One daemon on free ports (http.cors_origins set) receives by storescu a synthetic JPEG slide
(`scalestain synth`) and, by STOW-RS, the levels of a second, uncompressed synthetic slide (bodies above
the 1 MiB default limit, within http.max_stow_bytes). Checked:
- QIDO-RS: /studies (all, by UID, by a UID list, limit/offset, 400 on a bad parameter), /studies/{s}/series,
  /studies/{s}/series/{x}/instances (the SOP Instance UIDs sent), /series and /instances with matching
  (wildcards on Series Description, UID), includefield;
- WADO-RS metadata of each instance equals pydicom's to_json_dict() of the stored file for every attribute
  (sequences included), Pixel Data a BulkDataURI; series and study metadata list every instance;
- WADO-RS frames: the JPEG frames as stored (transfer-syntax=*) are byte-identical to pydicom's
  encapsulated frames of the stored file; application/octet-stream of the uncompressed slide equals
  pydicom's pixel_array; of the JPEG slide is within a JPEG decoder's rounding of pydicom/Pillow's decode;
  406 for a syntax that is not stored, ETag + immutable Cache-Control, 304 on If-None-Match;
- CORS: the allowed origin gets Access-Control-Allow-Origin, a preflight OPTIONS answers 204, another
  origin gets none; STOW above http.max_stow_bytes is 413, STOW of another media type 415;
- STOW-RS: 200 with the Referenced SOP Sequence, the instances found by QIDO, and a job appears in
  /api/v1/jobs for the stowed series.
"""
import json
import os
import sys
import urllib.error
import urllib.parse
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

ORIGIN = "http://viewer.test"
STOW_LIMIT = 20_000_000


def request(daemon, method, path, headers=None, data=None, timeout=30):
    req = urllib.request.Request(f"http://127.0.0.1:{daemon.http_port}{path}", data=data, method=method,
                                 headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def get_json(daemon, path, expect=200):
    status, headers, body = request(daemon, "GET", "/dicom-web" + path, {"Accept": "application/dicom+json"})
    if status != expect:
        lib.fail(f"GET /dicom-web{path} answered {status}, expected {expect}: {body[:300]!r}")
    if status != 200:
        return None
    if headers.get("Content-Type") != "application/dicom+json":
        lib.fail(f"GET /dicom-web{path}: Content-Type {headers.get('Content-Type')}")
    return json.loads(body)


def values(results, tag):
    return [r.get(tag, {}).get("Value", [None])[0] for r in results]


def multipart_parts(headers, body):
    return lib.multipart_parts(headers.get("Content-Type", ""), body)


def normalise(value):
    """DICOM JSON values compared where encoders legitimately differ: numbers as floats, empty values."""
    if isinstance(value, list):
        return [normalise(v) for v in value]
    if isinstance(value, dict):
        # An empty value may be written as "Value": [] or left out (PS3.18 F.2.5 allows both).
        return {k: normalise(v) for k, v in value.items()
                if k not in ("InlineBinary", "BulkDataURI") and not (k == "Value" and v in ([], [""], [None]))}
    if isinstance(value, (int, float)):
        return round(float(value), 6)
    if isinstance(value, str):
        try:
            return round(float(value), 6)
        except ValueError:
            return value.strip()
    return value


def compare_metadata(ours, path):
    ds = lib.read(path, pixels=False)
    theirs = ds.to_json_dict(bulk_data_threshold=1 << 30)
    mismatches = []
    for tag, element in theirs.items():
        if tag in ("7FE00010", "7FE00008", "7FE00009"):
            continue
        if tag not in ours:
            mismatches.append(f"{tag} missing")
            continue
        mine = ours[tag]
        if mine.get("vr") != element.get("vr") and not (element.get("vr") in ("OB", "OW", "UN") or mine.get("vr") == "UN"):
            mismatches.append(f"{tag}: vr {mine.get('vr')} != {element.get('vr')}")
        if "InlineBinary" in element or "BulkDataURI" in element:
            continue
        if normalise({"Value": mine.get("Value", [])}) != normalise({"Value": element.get("Value", [])}):
            mismatches.append(f"{tag}: {json.dumps(mine)[:200]} != {json.dumps(element)[:200]}")
    extra = set(ours) - set(theirs) - {"7FE00010"}
    if extra:
        mismatches.append(f"attributes pydicom does not see: {sorted(extra)}")
    if "BulkDataURI" not in ours.get("7FE00010", {}):
        mismatches.append(f"Pixel Data is not a BulkDataURI: {ours.get('7FE00010')}")
    if mismatches:
        lib.fail(f"metadata of {os.path.basename(path)} differs from pydicom's:\n" + "\n".join(mismatches[:20]))


def stored_path(daemon, study, series, sop):
    return os.path.join(daemon.storage, "instances", study, series, sop + ".dcm")


def stow(daemon, files, boundary="stow-boundary-1"):
    body = b""
    for f in files:
        with open(f, "rb") as fh:
            body += (f"--{boundary}\r\nContent-Type: application/dicom\r\n\r\n").encode() + fh.read() + b"\r\n"
    body += f"--{boundary}--\r\n".encode()
    return request(daemon, "POST", "/dicom-web/studies",
                   {"Content-Type": f'multipart/related; type="application/dicom"; boundary={boundary}',
                    "Accept": "application/dicom+json"}, body, timeout=60)


def body(args, procs):
    lib.require_tools("storescu")
    import numpy as np
    import pydicom
    from pydicom.encaps import generate_pixel_data_frame
    from pydicom.pixel_data_handlers.util import convert_color_space

    work = lib.fresh_dir(args.work)
    jpeg_files = lib.synth(args.cli, os.path.join(work, "synth-jpeg"), 1300, 900, "--tile", "256", "--seed", "3")
    raw_files = lib.synth(args.cli, os.path.join(work, "synth-raw"), 700, 600, "--tile", "256", "--seed", "4",
                          "--codec", "uncompressed")
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")), settings=[
        "jobs.stable_seconds=2", "jobs.workers=1", f'http.cors_origins=["{ORIGIN}"]',
        f"http.max_stow_bytes={STOW_LIMIT}"])
    lib.storescu(daemon.dicom_port, jpeg_files, calling_ae="E2EWEB")
    jpeg0 = lib.read(jpeg_files[0], pixels=False)
    study, series = str(jpeg0.StudyInstanceUID), str(jpeg0.SeriesInstanceUID)
    sops = {str(lib.read(f, pixels=False).SOPInstanceUID) for f in jpeg_files}

    # STOW-RS of the uncompressed slide (each level above the 1 MiB default body limit).
    raw0 = lib.read(raw_files[0], pixels=False)
    raw_study, raw_series = str(raw0.StudyInstanceUID), str(raw0.SeriesInstanceUID)
    if max(os.path.getsize(f) for f in raw_files) <= 1 << 20:
        lib.fail("the uncompressed slide's largest level is not above 1 MiB; the test would not show the STOW limit")
    status, headers, answer = stow(daemon, raw_files)
    if status != 200:
        lib.fail(f"STOW-RS answered {status}: {answer[:500]!r}")
    answer = json.loads(answer)
    referenced = answer.get("00081199", {}).get("Value", [])
    raw_sops = {str(lib.read(f, pixels=False).SOPInstanceUID) for f in raw_files}
    if {r["00081155"]["Value"][0] for r in referenced} != raw_sops or "00081198" in answer:
        lib.fail(f"STOW-RS answer does not reference exactly the instances sent: {json.dumps(answer)[:800]}")
    print(f"STOW-RS: {len(raw_files)} instances stored, largest {max(os.path.getsize(f) for f in raw_files)} bytes")
    status, _, _ = request(daemon, "POST", "/dicom-web/studies", {"Content-Type": "application/json"}, b"{}")
    if status != 415:
        lib.fail(f"STOW-RS of application/json answered {status}, expected 415")
    # Above the limit: the answer comes once the header is read (a raw socket, so that the client is not
    # still sending a body the server refuses when the answer arrives).
    import socket
    with socket.create_connection(("127.0.0.1", daemon.http_port), timeout=30) as sock:
        sock.sendall((f"POST /dicom-web/studies HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: {STOW_LIMIT + 10}\r\n"
                      'Content-Type: multipart/related; type="application/dicom"; boundary=b\r\n\r\n').encode())
        status_line = sock.recv(4096).split(b"\r\n", 1)[0].decode()
    if " 413 " not in status_line:
        lib.fail(f"STOW-RS above http.max_stow_bytes answered '{status_line}', expected 413")

    # QIDO-RS.
    studies = get_json(daemon, "/studies")
    if set(values(studies, "0020000D")) != {study, raw_study}:
        lib.fail(f"/studies found {values(studies, '0020000D')}, expected {study} and {raw_study}")
    if values(get_json(daemon, f"/studies?StudyInstanceUID={study}"), "0020000D") != [study]:
        lib.fail("/studies?StudyInstanceUID= does not find exactly that study")
    both = get_json(daemon, f"/studies?StudyInstanceUID={study},{raw_study}")
    if len(both) != 2:
        lib.fail(f"a UID list found {len(both)} studies")
    first, second = get_json(daemon, "/studies?limit=1"), get_json(daemon, "/studies?limit=1&offset=1")
    if len(first) != 1 or len(second) != 1 or values(first, "0020000D") == values(second, "0020000D"):
        lib.fail("limit/offset do not page through the studies")
    get_json(daemon, "/studies?limit=abc", expect=400)
    get_json(daemon, "/studies/1.2.3.4/series", expect=404)
    series_list = get_json(daemon, f"/studies/{study}/series")
    if series not in values(series_list, "0020000E"):
        lib.fail(f"/studies/{{s}}/series lacks {series}: {values(series_list, '0020000E')}")
    instances = get_json(daemon, f"/studies/{study}/series/{series}/instances")
    if set(values(instances, "00080018")) != sops:
        lib.fail(f"instances of {series}: {values(instances, '00080018')}, expected {sorted(sops)}")
    if not all(i.get("00081190", {}).get("Value") for i in instances):
        lib.fail("QIDO instances lack a Retrieve URL")
    description = str(jpeg0.get("SeriesDescription", ""))
    if description:
        wild = get_json(daemon, f"/series?SeriesDescription={urllib.parse.quote(description[:3])}*")
        if series not in values(wild, "0020000E"):
            lib.fail(f"/series?SeriesDescription={description[:3]}* does not find {series}")
    by_series = get_json(daemon, f"/instances?SeriesInstanceUID={raw_series}&includefield=00200013")
    if set(values(by_series, "00080018")) != raw_sops or "00200013" not in by_series[0]:
        lib.fail("/instances?SeriesInstanceUID= (stowed series) does not list the stowed instances")
    print(f"QIDO-RS: {len(studies)} studies, {len(series_list)} series, {len(instances)} instances")

    # WADO-RS metadata.
    for sop in sorted(sops):
        path = stored_path(daemon, study, series, sop)
        meta = get_json(daemon, f"/studies/{study}/series/{series}/instances/{sop}/metadata")
        compare_metadata(meta[0], path)
    for sop in sorted(raw_sops):
        compare_metadata(get_json(daemon, f"/studies/{raw_study}/series/{raw_series}/instances/{sop}/metadata")[0],
                         stored_path(daemon, raw_study, raw_series, sop))
    series_meta = get_json(daemon, f"/studies/{study}/series/{series}/metadata")
    study_meta = get_json(daemon, f"/studies/{study}/metadata")
    if len(series_meta) != len(sops) or len(study_meta) < len(sops):
        lib.fail(f"series metadata has {len(series_meta)} instances, study metadata {len(study_meta)}")
    must = ["00480006", "00480007", "52009229", "00480105", "00080008", "00209311", "00280008", "00200052"]
    missing = [t for t in must if t not in series_meta[0]]
    if missing:
        lib.fail(f"metadata lacks what dicom-microscopy-viewer needs: {missing}")
    print(f"WADO-RS metadata: {len(sops) + len(raw_sops)} instances equal to pydicom's reading")

    # WADO-RS frames, as stored.
    base = f"/dicom-web/studies/{study}/series/{series}/instances"
    checked = 0
    for sop in sorted(sops):
        path = stored_path(daemon, study, series, sop)
        ds = pydicom.dcmread(path)
        n = int(ds.get("NumberOfFrames", 1))
        expected = list(generate_pixel_data_frame(ds.PixelData, n))
        wanted = sorted({1, n, (n + 1) // 2})
        accept = 'multipart/related; type="application/octet-stream"; transfer-syntax=*'
        status, headers, payload = request(daemon, "GET", f"{base}/{sop}/frames/{','.join(map(str, wanted))}",
                                           {"Accept": accept})
        if status != 200:
            lib.fail(f"frames of {sop} answered {status}: {payload[:300]!r}")
        parts = multipart_parts(headers, payload)
        if [p for _, p in parts] != [expected[i - 1] for i in wanted]:
            lib.fail(f"stored frames {wanted} of {sop} differ from pydicom's encapsulated frames")
        if "immutable" not in headers.get("Cache-Control", "") or not headers.get("ETag"):
            lib.fail(f"frames lack ETag / immutable Cache-Control: {headers}")
        status, _, _ = request(daemon, "GET", f"{base}/{sop}/frames/1",
                               {"Accept": accept, "If-None-Match": headers["ETag"].replace(",".join(map(str, wanted)), "1")})
        if status != 304:
            lib.fail(f"If-None-Match with the frame's ETag answered {status}, expected 304")
        status, _, _ = request(daemon, "GET", f"{base}/{sop}/frames/1",
                               {"Accept": 'multipart/related; type="image/jls"; transfer-syntax=1.2.840.10008.1.2.4.80'})
        if status != 406:
            lib.fail(f"frames in a syntax not stored answered {status}, expected 406")
        # Decoded: within a JPEG decoder's rounding of Pillow's decode (through pydicom).
        status, headers, payload = request(daemon, "GET", f"{base}/{sop}/frames/1",
                                           {"Accept": 'multipart/related; type="application/octet-stream"; '
                                                      'transfer-syntax=1.2.840.10008.1.2.1'})
        if status != 200:
            lib.fail(f"decoded frame of {sop} answered {status}: {payload[:300]!r}")
        ours = np.frombuffer(multipart_parts(headers, payload)[0][1], np.uint8).reshape(ds.Rows, ds.Columns, -1)
        theirs = ds.pixel_array if n == 1 else ds.pixel_array[0]
        if str(ds.PhotometricInterpretation).startswith("YBR"):
            theirs = convert_color_space(theirs, "YBR_FULL", "RGB")
        diff = np.abs(ours.astype(int) - theirs.reshape(ours.shape).astype(int))
        if diff.mean() > 1.5 or diff.max() > 16:
            lib.fail(f"decoded frame 1 of {sop} differs from pydicom's: mean {diff.mean():.2f}, max {diff.max()}")
        checked += 1
    for sop in sorted(raw_sops):
        path = stored_path(daemon, raw_study, raw_series, sop)
        ds = pydicom.dcmread(path)
        n = int(ds.get("NumberOfFrames", 1))
        status, headers, payload = request(
            daemon, "GET", f"/dicom-web/studies/{raw_study}/series/{raw_series}/instances/{sop}/frames/{n}",
            {"Accept": "application/octet-stream", "Origin": ORIGIN})
        if status != 200:
            lib.fail(f"octet-stream frame of {sop} answered {status}: {payload[:300]!r}")
        theirs = ds.pixel_array if n == 1 else ds.pixel_array[n - 1]
        if multipart_parts(headers, payload)[0][1] != theirs.tobytes():
            lib.fail(f"frame {n} of the uncompressed {sop} differs from pydicom's pixel_array")
        if headers.get("Access-Control-Allow-Origin") != ORIGIN:
            lib.fail(f"no CORS header for {ORIGIN}: {headers}")
        checked += 1
    print(f"WADO-RS frames: {checked} instances byte-equal to pydicom (stored and decoded)")

    # CORS.
    status, headers, _ = request(daemon, "OPTIONS", "/dicom-web/studies",
                                 {"Origin": ORIGIN, "Access-Control-Request-Method": "GET",
                                  "Access-Control-Request-Headers": "accept"})
    if status != 204 or headers.get("Access-Control-Allow-Origin") != ORIGIN or "GET" not in headers.get(
            "Access-Control-Allow-Methods", ""):
        lib.fail(f"CORS preflight answered {status} {headers}")
    status, headers, _ = request(daemon, "GET", "/dicom-web/studies", {"Origin": "http://other.test"})
    if "Access-Control-Allow-Origin" in headers:
        lib.fail("an origin outside http.cors_origins got Access-Control-Allow-Origin")

    # The stowed series becomes a job like a C-STOREd one.
    lib.wait_until(lambda: any(j["series"] == raw_series for j in daemon.jobs()), 60,
                   "a job for the series stored by STOW-RS", log=daemon)
    print("STOW-RS series got a job")
    code = daemon.stop()
    if code != 0:
        lib.fail(f"scalestaind exited {code} after SIGTERM; log:\n" + daemon.log())


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
