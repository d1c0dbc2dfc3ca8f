"""WADO-RS retrieve of whole studies and series from scalestaind (PS3.18 10.4.1), by Orthanc's DICOMweb client
(Debian's orthanc + orthanc-dicomweb) and by a plain HTTP client.

scalestaind receives a synthetic JPEG slide (`scalestain synth`) by storescu and converts it (jobs.stable_seconds
short), so that its study holds the source series and the derived series. Orthanc reaches the daemon's
/dicom-web through a recording proxy in this test, which keeps the headers of each request Orthanc sends.
Checked:
- Orthanc pulls the whole study (POST /dicom-web/servers/scalestain/retrieve with the Study Instance UID):
  every instance of the study in the daemon's index arrives in Orthanc with the same SOP Instance UIDs. The
  Accept header Orthanc sent is recorded and printed; each instance Orthanc got is in the syntax PS3.18
  gives for that Accept (the stored one for transfer-syntax=*, Explicit VR Little Endian when none is named),
  its Pixel Data equal to the stored file's, or, transcoded, its pixels (pydicom) equal to the stored file's.
- The same pull by a server entry with "HasWadoRsUniversalTransferSyntax": false, so that Orthanc names no
  transfer syntax (the standard's default, Explicit VR Little Endian, is sent), after the study was deleted
  from Orthanc.
- A curl-style GET of a series with transfer-syntax=*: chunked, multipart/related; type="application/dicom",
  one part per instance whose bytes are the stored file's; an unknown study is 404, a syntax no instance
  can be sent in 406.
- Bounded memory: a second daemon holds a larger JPEG slide (8000x6000, not converted); its study retrieved
  transcoded (no syntax named: about 190 MiB of Explicit VR Little Endian, read here in pieces) and as stored
  raises the daemon's peak resident memory (VmHWM) by less than 32 MiB, below a quarter of the transcoded
  body, so an answer held in memory cannot pass; the client pauses after its first MiB, so that a
  transcoder running unboundedly ahead of it cannot pass either.

Run: /usr/bin/python3 tests/integration/test_dicomweb_retrieve.py --cli BUILD/service/scalestain --work DIR
"""
import http.client
import http.server
import json
import os
import sys
import threading
import time
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402
import orthanc_viewer_testlib as vlib  # noqa: E402
import test_daemon_orthanc  # noqa: E402

EXPLICIT_LE = "1.2.840.10008.1.2.1"
ANY = 'multipart/related; type="application/dicom"; transfer-syntax=*'
TIMEOUT = 300


class RecordingProxy:
    """An HTTP proxy on a free loopback port in front of `upstream` (host, port): forwards each GET as it
    came and answers with the upstream's status, headers and body; keeps (path, request headers)."""

    def __init__(self, upstream):
        self.requests = []
        proxy = self

        class Handler(http.server.BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def do_GET(self):  # noqa: N802 - the http.server name
                proxy.requests.append((self.path, {k.lower(): v for k, v in self.headers.items()}))
                conn = http.client.HTTPConnection(*upstream, timeout=120)
                headers = {k: v for k, v in self.headers.items() if k.lower() not in ("host", "connection")}
                conn.request("GET", self.path, headers=headers)
                r = conn.getresponse()
                body = r.read()
                self.send_response(r.status)
                for k, v in r.getheaders():
                    if k.lower() not in ("transfer-encoding", "content-length", "connection"):
                        self.send_header(k, v)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)
                conn.close()

            def log_message(self, *args):
                pass

        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.port = self.server.server_address[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def accept_of(self, path_end):
        """The Accept header (None: none sent) of the requests whose path ends with `path_end`."""
        return [h.get("accept") for p, h in self.requests if p.split("?")[0].endswith(path_end)]


def request(port, path, headers=None):
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def expected_syntax(accept, stored):
    """What PS3.18 8.7.3 gives an instance stored in `stored` for the Accept Orthanc sent (None or a range
    of multipart/related; type=application/dicom)."""
    if accept is None or accept.strip() == "*/*":
        return EXPLICIT_LE
    params = {k.strip().lower(): v.strip().strip('"') for k, _, v in (p.partition("=") for p in accept.split(";")[1:])}
    wanted = params.get("transfer-syntax", EXPLICIT_LE)
    return stored if wanted in ("*", stored) else wanted


def stored_instances(daemon, study_uid):
    """{SOP Instance UID: (series UID, stored path)} of the study in the daemon's index."""
    with daemon.index() as db:
        rows = db.execute("SELECT i.sop_instance_uid, i.series_instance_uid, i.path FROM instances i "
                          "JOIN series s ON s.series_instance_uid = i.series_instance_uid "
                          "WHERE s.study_instance_uid = ?", (study_uid,)).fetchall()
    return {r[0]: (r[1], os.path.join(daemon.storage, r[2])) for r in rows}


def stored_pixels(path, work):
    """The pixels of the stored file as pydicom decodes them: pixel_array, except for JPEG baseline, whose
    frames pydicom 2.3's Pillow handler leaves in YCbCr; those are taken from pydicom's frame list and decoded
    by Pillow to RGB, which the transcoded instance declares (Photometric Interpretation RGB)."""
    import io
    import numpy as np
    from PIL import Image
    from pydicom.encaps import generate_pixel_data_frame
    ds = lib.read(path)
    if str(ds.file_meta.TransferSyntaxUID) != "1.2.840.10008.1.2.4.50":
        return vlib.read_decodable(path, work).pixel_array
    frames = generate_pixel_data_frame(ds.PixelData, int(ds.get("NumberOfFrames", 1)))
    pixels = np.stack([np.asarray(Image.open(io.BytesIO(f)).convert("RGB")) for f in frames])
    return pixels if int(ds.get("NumberOfFrames", 1)) > 1 else pixels[0]


def check_orthanc_copy(orthanc, work, stored, accept, label):
    """Every instance of `stored` is in Orthanc, in the syntax `accept` asks for, with the stored pixels."""
    import numpy as np
    found = {}
    for instance in orthanc.request("GET", "/instances?expand"):
        found[instance["MainDicomTags"]["SOPInstanceUID"]] = instance["ID"]
    if set(found) != set(stored):
        lib.fail(f"{label}: Orthanc holds {len(found)} instances, the daemon's study {len(stored)}; missing "
                 f"{sorted(set(stored) - set(found))[:3]}, unexpected {sorted(set(found) - set(stored))[:3]}")
    syntaxes = {}
    for sop, path in sorted(stored.items()):
        theirs_path = os.path.join(work, f"{label}-{sop}.dcm")
        with open(theirs_path, "wb") as f:
            f.write(orthanc.request("GET", f"/instances/{found[sop]}/file"))
        ours, theirs = lib.read(path), lib.read(theirs_path)
        stored_ts, got_ts = str(ours.file_meta.TransferSyntaxUID), str(theirs.file_meta.TransferSyntaxUID)
        want = expected_syntax(accept, stored_ts)
        if got_ts != want:
            lib.fail(f"{label}: instance {sop} stored as {stored_ts} arrived as {got_ts}; the Accept {accept!r} "
                     f"asks for {want}")
        syntaxes[f"{stored_ts}->{got_ts}"] = syntaxes.get(f"{stored_ts}->{got_ts}", 0) + 1
        if str(theirs.SOPInstanceUID) != sop:
            lib.fail(f"{label}: Orthanc's file of {sop} holds SOP Instance UID {theirs.SOPInstanceUID}")
        if got_ts == stored_ts:
            if theirs.PixelData != ours.PixelData:
                lib.fail(f"{label}: instance {sop} arrived in its stored syntax with other Pixel Data")
        else:
            mine = stored_pixels(path, work)
            if int(ours.SamplesPerPixel) == 3 and theirs.PhotometricInterpretation != "RGB":
                lib.fail(f"{label}: instance {sop} transcoded to {got_ts} is {theirs.PhotometricInterpretation}, "
                         "not the RGB its decoder gives")
            if not np.array_equal(np.asarray(theirs.pixel_array), np.asarray(mine)):
                diff = np.abs(theirs.pixel_array.astype(int) - mine.astype(int)).max()
                lib.fail(f"{label}: instance {sop} transcoded {stored_ts} -> {got_ts}: its pixels differ from "
                         f"pydicom's decoding of the stored file (largest difference {diff})")
    print(f"{label}: Orthanc holds all {len(stored)} instances of the study, {syntaxes}")


def pull(orthanc, proxy, server, study_uid, stored, work, label):
    before = len(proxy.requests)
    answer = orthanc.request("POST", f"/dicom-web/servers/{server}/retrieve",
                             {"Resources": [{"Study": study_uid}]}, quiet=True, timeout=TIMEOUT)
    sent = proxy.requests[before:]
    retrieves = [h.get("accept") for p, h in sent if p.split("?")[0] == f"/dicom-web/studies/{study_uid}"]
    if len(retrieves) != 1:
        lib.fail(f"{label}: Orthanc sent {[p for p, _ in sent]}, not one GET of the study")
    print(f"{label}: Orthanc's Accept header: {retrieves[0]!r}")
    if answer is None:
        lib.fail(f"{label}: Orthanc's retrieve from the daemon failed (its log:\n{orthanc.process.log(20)})")
    print(f"{label}: Orthanc's retrieve answered {answer}")
    check_orthanc_copy(orthanc, work, stored, retrieves[0], label)
    return retrieves[0]


def check_curl_series(daemon, series_uid, study_uid, stored_of_series):
    path = f"/dicom-web/studies/{study_uid}/series/{series_uid}"
    status, headers, body = request(daemon.http_port, path, {"Accept": ANY})
    if status != 200:
        lib.fail(f"GET {path} with {ANY} answered {status}: {body[:300]!r}")
    ctype = headers.get("Content-Type", "")
    if not ctype.startswith("multipart/related") or 'type="application/dicom"' not in ctype:
        lib.fail(f"GET {path}: Content-Type {ctype}")
    if headers.get("Transfer-Encoding", "").lower() != "chunked":
        lib.fail(f"GET {path} is not streamed (chunked): {headers}")
    parts = lib.multipart_parts(ctype, body)
    got = {}
    for head, payload in parts:
        location = [line.split(":", 1)[1].strip() for line in head.split("\r\n")
                    if line.lower().startswith("content-location:")]
        got[location[0].rsplit("/", 1)[1] if location else "?"] = (head, payload)
    if set(got) != set(stored_of_series):
        lib.fail(f"GET {path}: parts of {sorted(got)}, the series holds {sorted(stored_of_series)}")
    for sop, file in stored_of_series.items():
        head, payload = got[sop]
        with open(file, "rb") as f:
            if payload != f.read():
                lib.fail(f"GET {path}: the part of {sop} is not the stored file's bytes")
        stored_ts = str(lib.read(file, pixels=False).file_meta.TransferSyntaxUID)
        if f"application/dicom; transfer-syntax={stored_ts}" not in head:
            lib.fail(f"GET {path}: the part of {sop} has headers {head!r}")
    print(f"GET {path} (transfer-syntax=*): {len(parts)} parts, each the stored file byte for byte")
    status, _, _ = request(daemon.http_port, "/dicom-web/studies/1.2.3.4.5", {"Accept": ANY})
    lib.check(status == 404, f"GET of an unknown study answered {status}, not 404")
    status, _, body = request(daemon.http_port, path, {
        "Accept": 'multipart/related; type="application/dicom"; transfer-syntax=1.2.840.10008.1.2.4.201'})
    lib.check(status == 406, f"GET {path} in a syntax no instance can be sent in answered {status}, not 406")


def check_bounded_memory(args, procs, work):
    mib = 1 << 20
    slide = lib.synth(args.cli, os.path.join(work, "big-slide"), 8000, 6000, "--seed", "3")
    study_uid = str(lib.read(slide[0], pixels=False).StudyInstanceUID)
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "big-storage")),
                        settings=["jobs.stable_seconds=86400"])
    lib.storescu(daemon.dicom_port, slide)
    before = lib.vm_hwm(daemon.proc.pid)
    sizes = {}
    for accept in ('multipart/related; type="application/dicom"', ANY):
        conn = http.client.HTTPConnection("127.0.0.1", daemon.http_port, timeout=120)
        conn.request("GET", f"/dicom-web/studies/{study_uid}", headers={"Accept": accept})
        r = conn.getresponse()
        if r.status != 200:
            lib.fail(f"GET of the large study with {accept} answered {r.status}: {r.read()[:300]!r}")
        total, tail = 0, b""
        while True:
            piece = r.read(mib)
            if not piece:
                break
            if total == 0:
                # A client that stops reading: the daemon must not make the answer ahead of it (the socket
                # buffers fill, then the transcoder waits). Without a bound, the 144 MiB level would be made
                # in memory while this client sleeps; with one, the sleep changes nothing.
                time.sleep(3)
            total += len(piece)
            tail = (tail + piece)[-200:]
        conn.close()
        if b"--\r\n" not in tail:
            lib.fail(f"the answer to {accept} is not closed by its boundary: {tail!r}")
        sizes[accept] = total
    after = lib.vm_hwm(daemon.proc.pid)
    transcoded = sizes['multipart/related; type="application/dicom"']
    rise, bound = after - before, 32 * mib
    print(f"large study: {transcoded / mib:.0f} MiB transcoded, {sizes[ANY] / mib:.0f} MiB as stored; VmHWM "
          f"{before / mib:.0f} -> {after / mib:.0f} MiB (rise {rise / mib:.1f} MiB, bound {bound / mib:.0f} MiB)")
    if bound >= transcoded / 4:
        lib.fail("the memory bound is not below a quarter of the transcoded study: the test would not show streaming")
    if rise > bound:
        lib.fail(f"peak memory rose by {rise} bytes over retrieves of {transcoded} and {sizes[ANY]} bytes")
    if daemon.stop() != 0:
        lib.fail("the second scalestaind did not exit 0 after SIGTERM")


def body(args, procs):
    plugins = vlib.require_orthanc("dicomweb")
    lib.require_tools("storescu")
    work = lib.fresh_dir(args.work)
    slide = lib.synth(args.cli, os.path.join(work, "slide"), 1200, 800, "--seed", "5")
    first = lib.read(slide[0], pixels=False)
    source_uid, study_uid = str(first.SeriesInstanceUID), str(first.StudyInstanceUID)
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")),
                        settings=["jobs.stable_seconds=2"])
    lib.storescu(daemon.dicom_port, slide)
    job = daemon.wait_jobs_finished({source_uid}, TIMEOUT)[source_uid]
    indexed = stored_instances(daemon, study_uid)
    stored = {sop: path for sop, (_, path) in indexed.items()}
    series = {s for s, _ in indexed.values()}
    if not job["derived"] or not set(job["derived"]) <= series or len(series) < 2:
        lib.fail(f"the study {study_uid} holds series {sorted(series)}; the job derived {job['derived']}")
    print(f"the daemon's study: {len(stored)} instances in {len(series)} series (source {source_uid})")

    proxy = RecordingProxy(("127.0.0.1", daemon.http_port))
    orthanc = vlib.PluginOrthanc(procs, work, plugins)
    # The servers of Orthanc's DICOMweb client are set at run time (PUT /dicom-web/servers/NAME).
    url = f"http://127.0.0.1:{proxy.port}/dicom-web/"
    orthanc.request("PUT", "/dicom-web/servers/scalestain", {"Url": url})
    orthanc.request("PUT", "/dicom-web/servers/plain", {"Url": url, "HasWadoRsUniversalTransferSyntax": "0"})

    accept = pull(orthanc, proxy, "scalestain", study_uid, stored, work, "orthanc-default")
    lib.check(accept is not None and "transfer-syntax=*" in accept,
              f"Orthanc's default Accept {accept!r} does not ask for the stored syntaxes")
    study_ids = [s["ID"] for s in orthanc.request("GET", "/studies?expand")
                 if s["MainDicomTags"].get("StudyInstanceUID") == study_uid]
    for sid in study_ids:
        orthanc.request("DELETE", f"/studies/{sid}")
    lib.check(not orthanc.request("GET", "/instances"), "Orthanc still holds instances after deleting the study")
    pull(orthanc, proxy, "plain", study_uid, stored, work, "orthanc-no-syntax")

    of_source = {sop: path for sop, (s, path) in indexed.items() if s == source_uid}
    check_curl_series(daemon, source_uid, study_uid, of_source)
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")

    check_bounded_memory(args, procs, work)


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
